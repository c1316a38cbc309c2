# mazeswarm: one image for every process of a live swarm (world, netem, robots, router).
# Layers are ordered so that editing the sources rebuilds only a small top layer: the dependencies
# (~930 MB: rerun-sdk, zenoh, numpy, matplotlib, pyarrow) are installed from pyproject.toml alone.
FROM python:3.11-slim AS base
ENV PATH=/opt/venv/bin:$PATH PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_CACHE_DIR=1 PYTHONUNBUFFERED=1 HOME=/tmp

# Dependencies: re-run only when pyproject.toml changes.
FROM base AS deps
RUN python -m venv /opt/venv
COPY pyproject.toml /tmp/deps/pyproject.toml
RUN python -c "import tomllib; print('\n'.join(tomllib.load(open('/tmp/deps/pyproject.toml', 'rb'))['project']['dependencies']))" \
        > /tmp/deps/requirements.txt \
    && pip install --no-compile -r /tmp/deps/requirements.txt \
    && python -m compileall -q /opt/venv/lib \
    && rm -rf /tmp/deps

# The project itself, as a wheel (the sources stay in this stage).
FROM base AS build
WORKDIR /src
COPY pyproject.toml README.md ./
COPY swarm ./swarm
COPY netem ./netem
COPY world ./world
COPY experiments ./experiments
RUN pip wheel -q --no-deps -w /wheels .

# Final stage: the interpreter, the venv, the project installed from its wheel (no compilers, no pip cache,
# no sources).
FROM deps
COPY --from=build /wheels /tmp/wheels
RUN pip install --no-compile --no-deps /tmp/wheels/*.whl \
    && python -m compileall -q /opt/venv/lib \
    && rm -rf /tmp/wheels
WORKDIR /app
# Rerun's CLI would write analytics under $HOME; there is no one to send them to.
RUN rerun analytics disable >/dev/null 2>&1 || true
CMD ["python", "-m", "swarm.run", "--help"]
