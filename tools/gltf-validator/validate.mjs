// Runs the Khronos glTF-Validator on each file named on the command line.
//
//     node validate.mjs FILE...
//
// For every file it prints one line of JSON to standard output:
//
//     {"file", "errors", "warnings", "infos", "hints",
//      "messages": [{"code", "message", "severity", "pointer"}]}
//
// Severity follows the validator: 0 error, 1 warning, 2 info, 3 hint.
//
// The exit code tells whether validation could run, not whether the asset is valid:
// 0 when every file was validated (even when an asset has errors, because judging the
// report is the caller's job), 2 when a file could not be read or the validator refused
// it (for example when it is neither glTF JSON nor GLB), and 64 on a usage error. A
// caller therefore never mistakes "the validator did not run" for "the asset is clean".
//
// External resources (the .bin and images beside a .gltf) are read relative to the
// asset's own folder, so that .gltf + files exports are validated whole, images included.

import { readFile } from "node:fs/promises";
import path from "node:path";
import process from "node:process";

import * as validator from "gltf-validator";

async function validateFile(file) {
  const fullPath = path.resolve(file);
  const bytes = new Uint8Array(await readFile(fullPath));
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(fullPath),
    // Zero means "no limit": a truncated list could hide the one error that matters.
    maxIssues: 0,
    // Without a timestamp the report of the same file is the same on every run.
    writeTimestamp: false,
    externalResourceFunction: async (uri) => {
      const resource = path.resolve(path.dirname(fullPath), decodeURIComponent(uri));
      // The validator turns a rejection into an IO_ERROR issue in the report, which is
      // what we want: a missing .bin or image is an error of the asset.
      return new Uint8Array(await readFile(resource));
    },
  });
  const issues = report.issues ?? {};
  return {
    file,
    errors: issues.numErrors ?? 0,
    warnings: issues.numWarnings ?? 0,
    infos: issues.numInfos ?? 0,
    hints: issues.numHints ?? 0,
    messages: (issues.messages ?? []).map((m) => ({
      code: String(m.code ?? ""),
      message: String(m.message ?? ""),
      severity: Number(m.severity ?? 0),
      pointer: String(m.pointer ?? ""),
    })),
  };
}

async function main() {
  const files = process.argv.slice(2);
  if (files.length === 0) {
    process.stderr.write("usage: node validate.mjs FILE...\n");
    return 64;
  }
  let failed = 0;
  // Files are validated one after another so that the output order is the argument order.
  for (const file of files) {
    try {
      const result = await validateFile(file);
      process.stdout.write(JSON.stringify(result) + "\n");
    } catch (error) {
      // The validator rejects with a plain string; file-system errors are Error objects.
      const message = error instanceof Error ? error.message : String(error);
      process.stderr.write(`validate.mjs: cannot validate ${file}: ${message}\n`);
      failed += 1;
    }
  }
  return failed === 0 ? 0 : 2;
}

process.exitCode = await main();
