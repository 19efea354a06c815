// Scenes that name their meshes by file: the references found, matched with the given files,
// and replaced by mesh ids (web/meshfiles.js, in plain node).

import assert from 'node:assert/strict';
import {test} from 'node:test';

import {baseName, matchMeshFiles, meshFileRefs, meshFormat, withMeshIds} from '../../web/meshfiles.js';

const scene = {
  version: 1,
  bodies: [
    {id: 0, shape: {type: 'mesh', file: '../../shared/data/asap_beam_assembly/0.obj', scale: 0.01}},
    {id: 1, shape: {type: 'box', size: [1, 1, 1]}},
    {id: 2, shape: {type: 'compound', parts: [
      {shape: {type: 'mesh', file: 'C:\\cad\\bolt.STL'}},
      {shape: {type: 'sphere', radius: 1}},
      {shape: {type: 'mesh', file: 'parts/0.obj'}},
    ]}},
    {id: 3, shape: {type: 'mesh', mesh: 'abc'}},
  ],
};

test('base names and formats come from the last path component and the extension', () => {
  assert.equal(baseName('../../a/b/0.obj'), '0.obj');
  assert.equal(baseName('C:\\cad\\bolt.STL'), 'bolt.STL');
  assert.equal(baseName('plain.stl'), 'plain.stl');
  assert.equal(meshFormat('bolt.STL'), 'stl');
  assert.equal(meshFormat('0.obj'), 'obj');
  assert.equal(meshFormat('scene.json'), null);
  assert.equal(meshFormat('obj'), null);
});

test('every mesh named by file is found, compound parts included, with its JSON pointer', () => {
  assert.deepEqual(meshFileRefs(scene), [
    {pointer: '/bodies/0/shape/file', file: '../../shared/data/asap_beam_assembly/0.obj', name: '0.obj'},
    {pointer: '/bodies/2/shape/parts/0/shape/file', file: 'C:\\cad\\bolt.STL', name: 'bolt.STL'},
    {pointer: '/bodies/2/shape/parts/2/shape/file', file: 'parts/0.obj', name: '0.obj'},
  ]);
  // Malformed scenes are the server's to report: nothing is found, nothing throws.
  assert.deepEqual(meshFileRefs(null), []);
  assert.deepEqual(meshFileRefs({bodies: 'x'}), []);
  assert.deepEqual(meshFileRefs({bodies: [null, {shape: {type: 'compound', parts: [null]}}]}), []);
});

test('given files are matched by name; missing, ambiguous and unused ones are told apart', () => {
  const refs = meshFileRefs(scene);
  const all = matchMeshFiles(refs, [{name: '0.obj'}, {name: 'bolt.STL'}, {name: 'extra.stl'}, {name: 'notes.txt'}]);
  assert.deepEqual([...all.files.keys()], ['0.obj', 'bolt.STL']);
  assert.deepEqual(all.missing, []);
  assert.deepEqual(all.unused, ['extra.stl']);

  const some = matchMeshFiles(refs, [{name: 'bolt.STL'}]);
  assert.deepEqual(some.missing.map((m) => m.pointer), ['/bodies/0/shape/file', '/bodies/2/shape/parts/2/shape/file']);
  assert.match(some.missing[0].detail, /^0\.obj was not given with the scene/);

  const twice = matchMeshFiles(refs, [{name: '0.obj'}, {name: '0.obj'}, {name: 'bolt.STL'}]);
  assert.equal(twice.missing.length, 2);
  assert.match(twice.missing[0].detail, /two dropped files/);

  const wrongType = matchMeshFiles([{pointer: '/bodies/0/shape/file', file: 'a.ply', name: 'a.ply'}], [{name: 'a.ply'}]);
  assert.match(wrongType.missing[0].detail, /must be \.obj or \.stl/);
});

test('file names are replaced by mesh ids in a copy; scale and everything else stay', () => {
  const ids = new Map([['0.obj', 'id0'], ['bolt.STL', 'idb']]);
  const out = withMeshIds(scene, ids);
  assert.deepEqual(out.bodies[0].shape, {type: 'mesh', scale: 0.01, mesh: 'id0'});
  assert.deepEqual(out.bodies[2].shape.parts[0].shape, {type: 'mesh', mesh: 'idb'});
  assert.deepEqual(out.bodies[2].shape.parts[2].shape, {type: 'mesh', mesh: 'id0'});
  assert.deepEqual(out.bodies[3].shape, {type: 'mesh', mesh: 'abc'});
  assert.equal(scene.bodies[0].shape.file, '../../shared/data/asap_beam_assembly/0.obj');  // untouched
  assert.deepEqual(meshFileRefs(out), []);
  assert.throws(() => withMeshIds(scene, new Map()), /no mesh id for/);
});
