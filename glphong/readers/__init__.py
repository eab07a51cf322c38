"""Mesh-file readers: faces over the scene model that turn what trimesh reads into `Object`s.

- `meshes`: a ``trimesh.Trimesh`` or ``trimesh.Scene`` to Meshes and Objects (shared geometry
  stays one Mesh), and the texture images trimesh gives (Pillow) to `Texture`s;
- `gltf`: glTF 2.0 and GLB: node tree, materials (metallic-roughness mapped to Phong), samplers'
  wrap modes, the file's camera;
- `obj`: OBJ with its MTL file: one object per material (Ka, Kd, Ks, Ns, map_Kd and the other
  maps `glphong.readers.obj` names).

They depend on the scene model only; `glphong.mesh_files` chooses among them by file suffix.
"""
