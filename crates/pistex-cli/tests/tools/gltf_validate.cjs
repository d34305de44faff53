// Validates a .gltf (and the files it names) with the Khronos glTF validator (npm package
// `gltf-validator`: `npm ci` in this folder installs the version package-lock.json pins; NODE_PATH
// works too): `node gltf_validate.cjs FILE.gltf`. Prints the
// report's counts and its issues; exits 1 if there is an error or a warning, 2 if the validator
// is missing or cannot read the file.
"use strict";
const fs = require("fs");
const path = require("path");
let validator;
try {
  validator = require("gltf-validator");
} catch (e) {
  console.error("gltf-validator not found (npm ci --prefix crates/pistex-cli/tests/tools)");
  process.exit(2);
}
const file = process.argv[2];
const bytes = new Uint8Array(fs.readFileSync(file));
validator
  .validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 100,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.resolve(path.dirname(file), decodeURIComponent(uri)), (err, data) =>
          err ? reject(err.toString()) : resolve(new Uint8Array(data)));
      }),
  })
  .then(
    (report) => {
      const i = report.issues;
      console.log(
        `${file}: ${i.numErrors} errors, ${i.numWarnings} warnings, ${i.numInfos} infos, ${i.numHints} hints`
      );
      for (const m of i.messages) console.log(`  ${m.code} ${m.pointer || ""}: ${m.message}`);
      process.exit(i.numErrors + i.numWarnings > 0 ? 1 : 0);
    },
    (err) => {
      console.error(String(err));
      process.exit(2);
    }
  );
