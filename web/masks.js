// Configurations as bit masks over the graph's bodies ("0x1f"), with BigInt: masks go up to 64
// bits. Plain functions with no imports, so the tests run them in node as well.

/** The masks of the children of `mask` that are in `present` (stable configurations). */
export function childMasks(mask, present) {
  const out = [];
  const m = BigInt(mask);
  for (let i = 0n, bits = m; bits; i++, bits >>= 1n) {
    if (bits & 1n) {
      const child = '0x' + (m ^ (1n << i)).toString(16);
      if (present.has(child)) out.push(child);
    }
  }
  return out;
}

/** The masks of the parents of `mask` in `present`: one more body of `root`. */
export function parentMasks(mask, root, present) {
  const out = [];
  const m = BigInt(mask);
  const missing = BigInt(root) & ~m;
  for (let i = 0n, bits = missing; bits; i++, bits >>= 1n) {
    if (bits & 1n) {
      const parent = '0x' + (m | (1n << i)).toString(16);
      if (present.has(parent)) out.push(parent);
    }
  }
  return out;
}

/** The mask left after removing the bodies `removed` (ids) from `root`; `bodies` maps bit -> id. */
export function maskAfter(root, bodies, removed) {
  let mask = BigInt(root);
  for (const id of removed) {
    const bit = bodies.indexOf(id);
    if (bit < 0) throw new Error(`body ${id} is not in the graph`);
    mask &= ~(1n << BigInt(bit));
  }
  return '0x' + mask.toString(16);
}
