// Builds ../static/editor.js (the page's editor: CodeMirror 6 and the page's glue, one file)
// and ../static/editor.LICENSE.txt (the licences of every package bundled into it).
//   npm ci && npm run build
import { build } from "esbuild";
import { readFileSync, writeFileSync, existsSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const here = dirname(fileURLToPath(import.meta.url));
const out = join(here, "..", "static");
const result = await build({
  entryPoints: [join(here, "src", "editor.js")], bundle: true, minify: true, format: "iife",
  target: ["es2020"], outfile: join(out, "editor.js"), metafile: true, legalComments: "none",
  banner: { js: "/* glphong tweak editor: CodeMirror 6 (MIT, see editor.LICENSE.txt) */" },
});

// Every package with a file in the bundle, and its licence text.
const packages = new Set();
for (const input of Object.keys(result.metafile.inputs)) {
  const m = input.match(/node_modules\/((?:@[^/]+\/)?[^/]+)\//);
  if (m) packages.add(m[1]);
}
const parts = ["Licences of the packages bundled into editor.js (built by glphong/tweak/editor/build.mjs)."];
for (const name of [...packages].sort()) {
  const dir = join(here, "node_modules", name);
  const pkg = JSON.parse(readFileSync(join(dir, "package.json"), "utf8"));
  const file = ["LICENSE", "LICENSE.md", "LICENSE.txt"].map((f) => join(dir, f)).find(existsSync);
  if (!file) throw new Error(`${name}: no licence file`);
  parts.push(`\n${"=".repeat(78)}\n${name} ${pkg.version} (${pkg.license})\n${"=".repeat(78)}\n\n` +
    readFileSync(file, "utf8").trim());
}
writeFileSync(join(out, "editor.LICENSE.txt"), parts.join("\n") + "\n");
console.log(`editor.js: ${packages.size} packages: ${[...packages].sort().join(", ")}`);
