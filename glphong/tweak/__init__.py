"""Interactive shader tweaking: a live page (``glphong tweak``) and hot reload from your own
editor (``glphong watch``).

- `protocol`: the page's messages, validated field by field (no GL, no server).
- `session`: the one tweak state every page shares, the edited shader sources (each mode's
  last good set) and the render thread.
- `worker`: the renderer in a child process, the only place a typed shader runs, bounded in
  time and memory and restarted when it overruns.
- `server`: the Starlette app (page, WebSocket, PNG and export downloads, the URL token)
  and uvicorn.
- `export`: the scene as TOML with the edited shaders beside it.
- `watch`: glslViewer-style polling of a shader folder.
- `cli`: the ``tweak`` and ``watch`` sub-commands.
- ``editor/``: the npm sources of ``static/editor.js`` (CodeMirror 6, bundled by
  ``editor/build.mjs``; the page loads nothing from the network).

Nothing here is imported by ``import glphong``; the server stack loads only when used.
"""
