"""Sphinx extension: drop repeated <script> entries from each page.

Jupyter Book 1.x with sphinx-thebe adds the inline thebe configuration twice to every page;
the second copy redeclares a constant and raises a SyntaxError in the browser."""


def _dedupe(app, pagename, templatename, context, doctree):
    files = context.get("script_files")
    if not files:
        return
    seen, out = set(), []
    for js in files:
        # an inline script may carry filename None or "": the same script either way
        key = (str(getattr(js, "filename", js) or ""), tuple(sorted(getattr(js, "attributes", {}).items())))
        if key in seen:
            continue
        seen.add(key)
        out.append(js)
    context["script_files"] = out


def setup(app):
    app.connect("html-page-context", _dedupe, priority=900)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
