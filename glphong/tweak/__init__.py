"""Interactive shader tweaking: a live page (``glphong tweak``) and hot reload from your own
editor (``glphong watch``).

- `protocol`: the page's messages, validated field by field (no GL, no server).
- `session`: the tweak state, the edited shader sources and the one render thread that owns
  the GL context.
- `server`: the Starlette app (page, WebSocket, PNG and export downloads) and uvicorn.
- `export`: the scene as TOML with the edited shaders beside it.
- `watch`: glslViewer-style polling of a shader folder.
- `cli`: the ``tweak`` and ``watch`` sub-commands.

Nothing here is imported by ``import glphong``; the server stack loads only when used.
"""
