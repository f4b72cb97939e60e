// Validates glTF/GLB files with the Khronos validator; exits 1 if any has an error.
// Usage: node tools/gltf/validate.mjs FILE...
import { readFileSync } from 'node:fs';
import { dirname, join } from 'node:path';
import validator from 'gltf-validator';
let bad = 0;
for (const f of process.argv.slice(2)) {
  // a .gltf's buffers (.bin beside it) are loaded from its folder
  const externalResourceFunction = (uri) =>
    Promise.resolve(new Uint8Array(readFileSync(join(dirname(f), decodeURIComponent(uri)))));
  const r = await validator.validateBytes(new Uint8Array(readFileSync(f)), { uri: f, externalResourceFunction });
  console.log(`${f}: ${r.issues.numErrors} errors, ${r.issues.numWarnings} warnings, ${r.issues.numInfos} infos`);
  for (const m of r.issues.messages.filter(m => m.severity <= 1)) console.log(`  ${m.severity === 0 ? 'error' : 'warning'} ${m.code} ${m.pointer ?? ''}: ${m.message}`);
  if (r.issues.numErrors > 0) bad++;
}
process.exit(bad ? 1 : 0);
