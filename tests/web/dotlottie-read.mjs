// Reads a .lottie with LottieFiles' own library (@dotlottie/dotlottie-js), for
// tests/test_dotlottie.py: prints {manifest, animations: {id: the Lottie JSON}} or fails.
import fs from "node:fs";
import { DotLottie, getManifest, ManifestSchema } from "@dotlottie/dotlottie-js";
import { safeParse } from "valibot";

const bytes = new Uint8Array(fs.readFileSync(process.argv[2]));
const manifest = await getManifest(bytes);
const checked = safeParse(ManifestSchema, manifest);
if (!checked.success) throw new Error("manifest does not match ManifestSchema: " + JSON.stringify(checked.issues));
const dotlottie = await new DotLottie().fromArrayBuffer(bytes.buffer);
const animations = {};
for (const animation of dotlottie.animations) animations[animation.id] = await animation.toJSON();
console.log(JSON.stringify({ manifest, animations }));
