// Builds the page of `suture view` into OUT: the bundle (esbuild: three.js, urdf-loader and the
// Foxglove ws-protocol client, no CDN, nothing fetched at run time), index.html, and the JSON
// schemas of the served channels: Foxglove's well-known ones from @foxglove/schemas, the
// project's own from schemas/. Usage: node build.mjs NODE_MODULES OUT
import { createRequire } from "node:module";
import { copyFileSync, mkdirSync, readdirSync, readFileSync, writeFileSync } from "node:fs";
import { dirname, join, resolve } from "node:path";
import { fileURLToPath } from "node:url";

const [nodeModules, out] = process.argv.slice(2).map((p) => resolve(p));
if (!nodeModules || !out) {
  console.error("usage: node build.mjs NODE_MODULES OUT");
  process.exit(2);
}
const here = dirname(fileURLToPath(import.meta.url));
// ES modules ignore NODE_PATH: the packages are required from build/'s node_modules by path.
const require = createRequire(join(nodeModules, "noop.js"));
const { build } = require("esbuild");
mkdirSync(join(out, "schemas"), { recursive: true });
await build({
  entryPoints: [join(here, "src", "main.js")],
  bundle: true,
  minify: true,
  format: "iife",
  target: "es2020",
  outfile: join(out, "bundle.js"),
  nodePaths: [nodeModules],
  logLevel: "warning",
});
copyFileSync(join(here, "index.html"), join(out, "index.html"));
const foxglove = require("@foxglove/schemas/jsonschema");
for (const name of ["FrameTransforms", "SceneUpdate", "Log"]) {
  writeFileSync(join(out, "schemas", `foxglove.${name}.json`), JSON.stringify(foxglove[name]));
}
for (const f of readdirSync(join(here, "schemas"))) {
  // Parsed and written again: a schema that is not JSON fails the build here, not in a client.
  writeFileSync(join(out, "schemas", f), JSON.stringify(JSON.parse(readFileSync(join(here, "schemas", f), "utf8"))));
}
console.log(`view page: ${out}`);
