# Tessera container images: one build stage, two slim runtime targets.
#
#   podman build -f deploy/Dockerfile --target worker      -t tessera-worker .
#   podman build -f deploy/Dockerfile --target coordinator -t tessera-coordinator .
#
# BASE_IMAGE is any Debian 12 (bookworm) image: the official one where a registry is
# reachable, or a local one made with mmdebstrap (tests/container/base-image.sh).
# BINARIES picks where the programs come from: `build` (the default) compiles them here;
# `prebuilt` takes them from the context's prebuilt/ folder (bin/ and the package lists
# deploy/runtime-packages.sh writes), which is how the test suite puts the binaries it has
# just tested into the images it tests (tests/container/build-images.sh).
ARG BASE_IMAGE=debian:bookworm-slim
ARG BINARIES

FROM ${BASE_IMAGE} AS build
WORKDIR /src
COPY scripts/setup.sh scripts/setup.sh
# The same package list as a developer machine, so the image never drifts from it. Keep the
# downloaded .deb files out of the layer (they may come from a mounted cache).
RUN echo 'Binary::apt::APT::Keep-Downloaded-Packages "true";' > /etc/apt/apt.conf.d/10keep \
 && scripts/setup.sh --deps-only && rm -rf /var/lib/apt/lists/* /etc/apt/apt.conf.d/10keep
COPY . /src/
RUN cmake --preset release -DTESSERA_BUILD_TESTS=OFF >/dev/null \
 && cmake --build build --parallel "$(nproc)" --target tessera-worker tessera-coordinator \
 && mkdir -p /out/bin \
 && for b in tessera-worker tessera-coordinator; do \
      cp build/bin/$b /out/bin/ && deploy/runtime-packages.sh build/bin/$b > /out/$b.packages; \
    done

FROM scratch AS prebuilt
COPY prebuilt/ /out/

# `${BINARIES:-build}` rather than an ARG default: podman 4.3 decides which stages a target
# needs from --build-arg values only, and would skip the build stage of a default.
FROM ${BINARIES:-build} AS binaries

FROM ${BASE_IMAGE} AS runtime-base
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends catatonit \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --create-home --home-dir /var/lib/tessera --uid 10001 tessera

FROM runtime-base AS worker
COPY --from=binaries /out/tessera-worker.packages /tmp/packages
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $(cat /tmp/packages) \
 && rm -rf /var/lib/apt/lists/* /tmp/packages
COPY --from=binaries /out/bin/tessera-worker /usr/local/bin/tessera-worker
USER tessera
WORKDIR /var/lib/tessera
# Prometheus metrics, served only when TESSERA_METRICS_LISTEN (or --metrics-listen) is set.
EXPOSE 9464
# catatonit is PID 1: it forwards SIGTERM to the worker, which returns its lease and exits.
# Settings come from flags or TESSERA_* environment variables (see `tessera-worker --help`).
ENTRYPOINT ["/usr/bin/catatonit", "--", "/usr/local/bin/tessera-worker"]
CMD ["--cache", "/var/lib/tessera/cache"]

FROM runtime-base AS coordinator
COPY --from=binaries /out/tessera-coordinator.packages /tmp/packages
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $(cat /tmp/packages) \
 && rm -rf /var/lib/apt/lists/* /tmp/packages \
 && mkdir -p /var/lib/tessera/state && chown tessera /var/lib/tessera/state
COPY --from=binaries /out/bin/tessera-coordinator /usr/local/bin/tessera-coordinator
USER tessera
WORKDIR /var/lib/tessera
VOLUME /var/lib/tessera/state
# gRPC; 8080 is the HTTP listener (dashboard, /metrics) when TESSERA_HTTP_LISTEN is set.
EXPOSE 7411 8080
ENTRYPOINT ["/usr/bin/catatonit", "--", "/usr/local/bin/tessera-coordinator"]
CMD ["--listen", "0.0.0.0:7411", "--state", "/var/lib/tessera/state"]
