# syntax=docker/dockerfile:1
# deploy/k8s/Dockerfile: an image with the headless `dtras` (release build) for the Kubernetes
# Jobs beside this file. Build it from the repository root (the context must be the root):
#   docker build -f deploy/k8s/Dockerfile -t dtras-studio:latest .
# Features: `app` alone. `dtras montecarlo` (it draws histograms) is compiled only with `app`;
# `hardware` (serial ports) and `rerun` (the heaviest dependency) are left out. The app's
# window and GPU libraries are loaded at run time only when a window opens, so the runtime
# image needs none of them. Not built here (docs/scaling.md): treat it as untested.
#
# The image holds /usr/local/bin/dtras, /usr/local/bin/dtras-merge (deploy/slurm/merge.sh) and
# the scenarios and parameter sets under /opt/dtras/assets; it runs as user 10001.

FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked --no-default-features --features app --bin dtras \
    && cp target/release/dtras /usr/local/bin/dtras

FROM debian:bookworm-slim
COPY --from=build /usr/local/bin/dtras /usr/local/bin/dtras
COPY deploy/slurm/merge.sh /usr/local/bin/dtras-merge
COPY assets /opt/dtras/assets
RUN useradd --uid 10001 --user-group --no-create-home --home-dir /nonexistent dtras
USER 10001:10001
WORKDIR /data
CMD ["dtras", "--help"]
