# ALEC Lab experiment service: `alec serve` (API + dispatcher + local executor), configured only
# by ALEC_* environment variables (backend/settings.py). The same image runs the Ray head and
# workers of the `ray` profile in docker-compose.yml.
#
# Dependencies come from uv.lock (exported, with every extra). The lock's torch is the CPU build
# (2.13.0+cpu, a wheel on the developers' disk); the image takes that version from PyTorch's CPU index.

FROM python:3.11-slim-bookworm AS python
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 UV_LINK_MODE=copy
RUN pip install --no-cache-dir "uv==0.13.14"
WORKDIR /app
COPY pyproject.toml uv.lock README.md ./
RUN uv venv /app/.venv \
    && uv export --frozen --no-dev --no-hashes --no-emit-project --all-extras -o /tmp/requirements.txt \
    && VIRTUAL_ENV=/app/.venv uv pip install --no-cache --compile-bytecode -r /tmp/requirements.txt \
       --extra-index-url https://download.pytorch.org/whl/cpu --index-strategy unsafe-best-match
COPY sim sim
COPY agent agent
COPY lab lab
COPY backend backend
COPY live live
COPY cli cli
COPY alembic.ini ./
# The paper page links to the hand-written reproduction notes (GET /api/paper/notes).
COPY docs/reproduction-notes.md docs/
RUN VIRTUAL_ENV=/app/.venv uv pip install --no-cache --no-deps -e .

# The dashboard: its build generates API types from this very backend (needs the venv above).
FROM python AS dashboard
COPY --from=node:22-bookworm-slim /usr/local/bin/node /usr/local/bin/node
COPY --from=node:22-bookworm-slim /usr/local/lib/node_modules /usr/local/lib/node_modules
RUN ln -s /usr/local/lib/node_modules/npm/bin/npm-cli.js /usr/local/bin/npm
COPY frontend frontend
RUN cd frontend && rm -rf node_modules dist && npm ci --no-audit --no-fund \
    && ALEC_PYTHON=/app/.venv/bin/python npm run build

FROM python AS service
COPY --from=dashboard /app/frontend/dist /app/frontend/dist
ENV PATH=/app/.venv/bin:$PATH \
    ALEC_HOST=0.0.0.0 \
    ALEC_PORT=8000 \
    ALEC_DATA_DIR=/data
VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s \
    CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ.get('ALEC_PORT', '8000') + '/healthz')"]
CMD ["alec", "serve"]
