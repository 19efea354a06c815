// Scenes that name their meshes by file ({"type": "mesh", "file": "parts/0.obj"}), as a CAD
// export or the CLI's scenes do: which files such a scene needs, how to match them with the files
// a user dropped beside it, and the scene with each file name replaced by the id of the uploaded
// mesh. Pure (no DOM, no fetch), so node tests it.

/** The last component of a path written with / or \ ("../data/0.obj" -> "0.obj"). */
export function baseName(path) {
  const parts = String(path).split(/[\\/]/);
  return parts[parts.length - 1];
}

/** The mesh format the server takes for a file name, by its extension: 'obj', 'stl' or null. */
export function meshFormat(name) {
  const m = /\.(obj|stl)$/i.exec(name);
  return m ? m[1].toLowerCase() : null;
}

/**
 * Every shape of `scene` that names a mesh by "file", in document order:
 * [{pointer, file, name}], where `pointer` is the JSON pointer of the "file" member and `name`
 * the file's base name. Compound parts are searched too. Anything malformed is skipped: the
 * server reports it when the scene is posted.
 */
export function meshFileRefs(scene) {
  const refs = [];
  const visit = (shape, pointer) => {
    if (!shape || typeof shape !== 'object') return;
    if (shape.type === 'mesh' && typeof shape.file === 'string') {
      refs.push({pointer: `${pointer}/file`, file: shape.file, name: baseName(shape.file)});
    }
    if (shape.type === 'compound' && Array.isArray(shape.parts)) {
      shape.parts.forEach((part, k) => visit(part && part.shape, `${pointer}/parts/${k}/shape`));
    }
  };
  const bodies = scene && Array.isArray(scene.bodies) ? scene.bodies : [];
  bodies.forEach((body, i) => visit(body && body.shape, `/bodies/${i}/shape`));
  return refs;
}

/**
 * Matches the references of a scene with the dropped files (anything with a `name`) by base
 * name. Returns {files: Map(name -> file) of the files to upload, in order of first use,
 * missing: [{pointer, detail}] for every reference without a file, unused: [names] of dropped
 * mesh files that no shape names}. Two dropped files with the same name are ambiguous and listed
 * as missing.
 */
export function matchMeshFiles(refs, dropped) {
  const byName = new Map();
  const twice = new Set();
  for (const f of dropped) {
    if (byName.has(f.name)) twice.add(f.name);
    byName.set(f.name, f);
  }
  const files = new Map();
  const missing = [];
  for (const ref of refs) {
    if (twice.has(ref.name)) {
      missing.push({pointer: ref.pointer, detail: `${ref.name}: two dropped files have this name`});
    } else if (!byName.has(ref.name)) {
      missing.push({pointer: ref.pointer, detail: `${ref.name} was not given with the scene (it names "${ref.file}")`});
    } else if (!meshFormat(ref.name)) {
      missing.push({pointer: ref.pointer, detail: `${ref.name}: a mesh file must be .obj or .stl`});
    } else {
      files.set(ref.name, byName.get(ref.name));
    }
  }
  const named = new Set(refs.map((r) => r.name));
  const unused = [...byName.keys()].filter((n) => meshFormat(n) && !named.has(n));
  return {files, missing, unused};
}

/**
 * A copy of `scene` in which every shape that names a file names the stored mesh instead:
 * "file" is dropped and "mesh" set to `ids.get(baseName(file))`; scale and everything else stay.
 */
export function withMeshIds(scene, ids) {
  const copy = structuredClone(scene);
  const visit = (shape) => {
    if (!shape || typeof shape !== 'object') return;
    if (shape.type === 'mesh' && typeof shape.file === 'string') {
      const id = ids.get(baseName(shape.file));
      if (id === undefined) throw new Error(`no mesh id for ${shape.file}`);
      delete shape.file;
      shape.mesh = id;
    }
    if (shape.type === 'compound' && Array.isArray(shape.parts)) {
      shape.parts.forEach((part) => visit(part && part.shape));
    }
  };
  for (const body of copy.bodies || []) visit(body && body.shape);
  return copy;
}
