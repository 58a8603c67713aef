format: jb-book
root: intro
chapters:
  - file: muscle
  - file: validation
  - file: body
  - file: energetics
  - file: results
  - file: beyond
  - file: discussion
