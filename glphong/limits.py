"""Constants that the entry layer (`glphong.renderer`) and the CPU oracle (`glphong.cpu`) share,
in a module below both of them (both import it; it imports nothing of glphong)."""

#: The built-in shading modes (docs/conventions.md section 2).
SHADINGS = ("phong", "gouraud", "flat")
#: The CPU oracle's largest frame (8192 x 8192): its per-pixel buffers stay under ~3 GB.
MAX_CPU_PIXELS = 8192 * 8192
