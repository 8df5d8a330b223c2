// Writes the ring id (laser_number: 0-31 up_lidar, 32-63 down_lidar) of each point of an Argoverse 2
// sweep (.feather, Apache Arrow IPC with LZ4-frame buffers) as one uint8 per point, in the sweep's
// point order: the order of the derived .bin beside the real frame, which has no laser column. The
// beams of two stacked sensors cannot be told apart by elevation alone, so `dataset-stats
// --ring-files` reads them from here. With a derived .bin as the third argument, it first checks
// that the .bin holds the sweep's points in the same order.
// Usage: node av2_points.mjs SWEEP.feather OUT.rings.u8 [DERIVED.bin]   (needs apache-arrow, lz4js)
import { tableFromIPC, compressionRegistry } from 'apache-arrow';
import lz4js from 'lz4js';
import fs from 'fs';

const [src, dst, derived] = process.argv.slice(2);
if (!src || !dst) {
  console.error('usage: node av2_points.mjs SWEEP.feather OUT.rings.u8 [DERIVED.bin]');
  process.exit(2);
}
// Codec 0 is LZ4_FRAME in the Arrow IPC format; apache-arrow ships no decoder for it.
compressionRegistry.set(0, { encode: null, decode: (b) => lz4js.decompress(b) });
const table = tableFromIPC(fs.readFileSync(src));
function column(name) {
  const c = table.getChild(name);
  if (!c) {
    console.error(`${src}: no column '${name}' (expected an Argoverse 2 lidar sweep: x, y, z, intensity, laser_number)`);
    process.exit(1);
  }
  // Float16 columns come back as their raw 16-bit patterns.
  const raw = c.toArray();
  return String(c.type) === 'Float16' ? Float32Array.from(raw, halfToFloat) : raw;
}
function halfToFloat(h) {
  const sign = h & 0x8000 ? -1 : 1, exp = (h >> 10) & 0x1f, frac = h & 0x3ff;
  if (exp === 0) return sign * frac * 2 ** -24;
  if (exp === 31) return frac ? NaN : sign * Infinity;
  return sign * (1 + frac / 1024) * 2 ** (exp - 15);
}
const n = table.numRows;
const laser = column('laser_number');
if (derived) {
  const buf = fs.readFileSync(derived);
  const pts = new Float32Array(buf.buffer, buf.byteOffset, buf.byteLength / 4);
  if (pts.length !== n * 4) {
    console.error(`${derived}: ${pts.length / 4} points, the sweep ${n}: not the same sweep`);
    process.exit(1);
  }
  const cols = ['x', 'y', 'z', 'intensity'].map(column);
  for (let i = 0; i < n; i++)
    for (let k = 0; k < 4; k++)
      if (pts[i * 4 + k] !== Math.fround(Number(cols[k][i]))) {
        console.error(`${derived}: point ${i} column ${k} differs from the sweep's: not the same point order`);
        process.exit(1);
      }
}
// Temp file + rename: a half-written file would be refused later for its length, not here.
fs.writeFileSync(dst + '.tmp', Uint8Array.from(laser));
fs.renameSync(dst + '.tmp', dst);
console.log(`${dst}: ${n} ring ids (0-63)${derived ? `, point order checked against ${derived}` : ''}`);
