// Run the Khronos glTF-Validator on .glb/.gltf files and print the JSON report(s).
// usage: node validate.mjs FILE [FILE...]  -> one report object, or an array for several files
// (several files per call because node + validator start-up dominates for small assets)
import { readFile } from 'node:fs/promises';
import path from 'node:path';
import * as validator from 'gltf-validator';

async function validateFile(file) {
  const full = path.resolve(file);
  const data = await readFile(full);
  return validator.validateBytes(new Uint8Array(data), {
    uri: path.basename(full),
    maxIssues: 0, // report every issue, not the first 100
    writeTimestamp: false, // keep the report reproducible
    // external buffers/images resolve beside the .gltf, so they are validated too
    externalResourceFunction: (uri) =>
      readFile(path.resolve(path.dirname(full), decodeURIComponent(uri))).then(
        (buf) => new Uint8Array(buf),
      ),
  });
}

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error('usage: node validate.mjs FILE [FILE...]');
  process.exit(2);
}
try {
  const reports = [];
  for (const f of files) reports.push(await validateFile(f));
  process.stdout.write(JSON.stringify(files.length === 1 ? reports[0] : reports, null, 1) + '\n');
} catch (err) {
  console.error(`validator could not run: ${err}`);
  process.exit(2);
}
