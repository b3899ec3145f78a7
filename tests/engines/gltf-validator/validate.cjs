// The Khronos glTF Validator on each file named: one JSON report per line on standard output
// (tests/engines/test_gltf_export.py reads them). Usage: node validate.cjs FILE.gltf|FILE.glb...
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

async function main(files) {
  for (const file of files) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
      uri: path.basename(file),
      maxIssues: 0, // every issue
      externalResourceFunction: (uri) => Promise.reject(new Error(`external resource ${uri}: not expected`)),
    });
    process.stdout.write(JSON.stringify({ file, report }) + '\n');
  }
}

main(process.argv.slice(2)).catch((error) => {
  process.stderr.write(`validate.cjs: ${error}\n`);
  process.exit(1);
});
