// Validate a glTF asset with the Khronos glTF-Validator (npm package gltf-validator).
// Usage: node tests/gltf_validate.js FILE   (NODE_PATH must reach gltf-validator)
// Prints the report's issues as JSON: {"numErrors", "numWarnings", "numInfos", "numHints", "messages"}.
const fs = require("fs");
const validator = require("gltf-validator");

const file = process.argv[2];
const bytes = new Uint8Array(fs.readFileSync(file));
validator
  .validateBytes(bytes, {
    uri: file,
    maxIssues: 200,
    externalResourceFunction: (uri) => Promise.reject(new Error(`external resource ${uri}`)),
  })
  .then((report) => {
    console.log(JSON.stringify(report.issues));
  })
  .catch((error) => {
    console.error(String(error));
    process.exit(1);
  });
