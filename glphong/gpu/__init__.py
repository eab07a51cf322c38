"""The GPU path: headless OpenGL contexts (EGL, OSMesa), GLSL program loading, the renderer."""
