// Checks that the Foxglove schemas the project ships (portal_service/transport/schemas) are
// @foxglove/schemas' JSON schemas unchanged. Prints one JSON line; exits 1 on a difference.
//   node check_schemas.mjs DIR
import { readFileSync, readdirSync } from "node:fs";
import { join } from "node:path";
import { isDeepStrictEqual } from "node:util";
import * as foxgloveSchemas from "@foxglove/schemas/jsonschema.js";

const [dir] = process.argv.slice(2);
const result = {};
for (const file of readdirSync(dir).filter((f) => f.startsWith("foxglove.") && f.endsWith(".json"))) {
  const name = file.slice("foxglove.".length, -".json".length);
  result[file] = isDeepStrictEqual(JSON.parse(readFileSync(join(dir, file), "utf8")), foxgloveSchemas[name]);
}
console.log(JSON.stringify(result));
process.exit(Object.keys(result).length > 0 && Object.values(result).every(Boolean) ? 0 : 1);
