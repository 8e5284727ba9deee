// Reference MikkTSpace (npm `mikktspace`, WASM) over a binary file, for the tests and benchmarks.
// usage: node mikktspace_ref.mjs IN.bin OUT.bin
// IN: float32 little-endian, three blocks for F unwelded triangles:
//     positions (9F floats), normals (9F), uvs (6F) -> 24F floats in all.
// OUT: float32 tangents, 4 per corner (12F floats), exactly what generateTangents returns.
// stderr gets one line "wasm_ms=<time inside generateTangents>" so callers can time the kernel.
import { readFileSync, writeFileSync } from "node:fs";
import { createRequire } from "node:module";

const require = createRequire(import.meta.url);
// the CommonJS entry point loads the WASM synchronously in node (the ESM one needs a bundler)
const { generateTangents } = require("mikktspace");

const [inPath, outPath] = process.argv.slice(2);
if (!inPath || !outPath) {
  console.error("usage: node mikktspace_ref.mjs IN.bin OUT.bin");
  process.exit(2);
}
const buf = readFileSync(inPath);
const all = new Float32Array(buf.buffer, buf.byteOffset, buf.byteLength / 4);
if (all.length % 24 !== 0) {
  console.error(`input has ${all.length} floats, not a multiple of 24`);
  process.exit(2);
}
const nTri = all.length / 24;
const positions = all.slice(0, 9 * nTri);
const normals = all.slice(9 * nTri, 18 * nTri);
const uvs = all.slice(18 * nTri, 24 * nTri);
const t0 = process.hrtime.bigint();
const tangents = generateTangents(positions, normals, uvs);
const ms = Number(process.hrtime.bigint() - t0) / 1e6;
if (tangents.length !== 12 * nTri) {
  console.error(`generateTangents returned ${tangents.length} floats for ${nTri} triangles`);
  process.exit(1);
}
writeFileSync(outPath, Buffer.from(tangents.buffer, tangents.byteOffset, tangents.byteLength));
console.error(`wasm_ms=${ms.toFixed(3)}`);
