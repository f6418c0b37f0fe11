// After `vite build`: Swagger UI's assets from the swagger-ui-dist package (maintained by the
// Swagger UI project, pinned in package-lock.json) into dist/swagger/, where FastAPI's /docs
// loads them. The API docs then work on a machine without internet: no page the service serves
// refers to a CDN.
import { copyFileSync, mkdirSync } from 'node:fs';
import { createRequire } from 'node:module';
import { dirname, join } from 'node:path';
import { frontendDir } from './py.mjs';

const require = createRequire(join(frontendDir, 'package.json'));
const src = dirname(require.resolve('swagger-ui-dist/package.json'));
const out = join(frontendDir, 'dist', 'swagger');
const FILES = ['swagger-ui-bundle.js', 'swagger-ui.css', 'favicon-32x32.png', 'LICENSE', 'NOTICE'];
mkdirSync(out, { recursive: true });
for (const f of FILES) copyFileSync(join(src, f), join(out, f));
const { version } = require('swagger-ui-dist/package.json');
console.log(`copy-swagger: Swagger UI ${version} → dist/swagger/ (${FILES.length} files)`);
