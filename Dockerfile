# mazeswarm: one image for every process of a live swarm (world, netem, robots, router).
# Build stage: install the package into a virtual environment.
FROM python:3.11-slim AS build
RUN python -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_CACHE_DIR=1
WORKDIR /src
COPY pyproject.toml README.md ./
COPY swarm ./swarm
COPY netem ./netem
COPY world ./world
COPY experiments ./experiments
RUN pip install --no-compile . && python -m compileall -q /opt/venv/lib

# Final stage: the interpreter, the venv, nothing else (no compilers, no pip cache, no sources).
FROM python:3.11-slim
COPY --from=build /opt/venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH PYTHONUNBUFFERED=1 HOME=/tmp
WORKDIR /app
# Rerun's CLI would write analytics under $HOME; there is no one to send them to.
RUN rerun analytics disable >/dev/null 2>&1 || true
CMD ["python", "-m", "swarm.run", "--help"]
