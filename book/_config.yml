title: lampreyib
author: the lampreyib developers
copyright: "2026"
only_build_toc_files: true
exclude_patterns: ["_build", "_extra", "**.ipynb_checkpoints"]

execute:
  execute_notebooks: force
  timeout: 1200
  allow_errors: false
  stderr_output: remove-warn

parse:
  myst_enable_extensions: [dollarmath, amsmath, colon_fence, deflist]

html:
  favicon: favicon.svg
  use_repository_button: false
  use_issues_button: false
  use_edit_page_button: false

sphinx:
  local_extensions:
    dedupe_scripts: _ext/
  config:
    suppress_warnings: ["mystnb.unknown_mime_type"]
    nb_render_markdown_format: myst
    mathjax_path: ../mathjax/tex-chtml.js
    html_extra_path: ["_extra"]
    html_context:
      default_mode: light
    html_show_sourcelink: false
