# Tessera container images: one build stage, two slim runtime targets.
#
#   podman build -f deploy/Dockerfile --target worker      -t tessera-worker .
#   podman build -f deploy/Dockerfile --target coordinator -t tessera-coordinator .
#
# BASE_IMAGE is any Debian 12 (bookworm) image: the official one where a registry is
# reachable, or a local one made with debootstrap (tests/container/base-image.sh).
ARG BASE_IMAGE=debian:bookworm-slim

FROM ${BASE_IMAGE} AS build
# Optional compiler cache mounted by the builder (tests/container/run.sh does); unset, the
# build simply compiles everything.
ARG CCACHE_DIR=
ENV CCACHE_DIR=${CCACHE_DIR}
WORKDIR /src
COPY scripts/setup.sh scripts/setup.sh
# The same package list as a developer machine, so the image never drifts from it. Keep the
# downloaded .deb files out of the layer (they may come from a mounted cache).
RUN echo 'Binary::apt::APT::Keep-Downloaded-Packages "true";' > /etc/apt/apt.conf.d/10keep \
 && scripts/setup.sh --deps-only && rm -rf /var/lib/apt/lists/* /etc/apt/apt.conf.d/10keep
# Where the tree is built. A builder that mounts the host's compiler cache passes the tree's
# path on the host, so that the host build's cache entries (keyed by absolute paths) hit; it
# only matters for this stage, not for the images.
# podman's layer cache keys a COPY by its content, not by the value of SRC_DIR in its
# destination: the same tree built before under another path was reused, and left the tree
# there. A RUN that uses SRC_DIR carries its value into the cache key of every later step.
ARG SRC_DIR=/src
RUN mkdir -p "$SRC_DIR"
COPY . ${SRC_DIR}/
RUN cd "$SRC_DIR" && if [ -z "$CCACHE_DIR" ]; then export CCACHE_DISABLE=1; fi \
 && cmake --preset release -DTESSERA_BUILD_TESTS=OFF >/dev/null \
 && cmake --build build --parallel "$(nproc)" --target tessera tessera-worker tessera-coordinator
# Runtime packages are derived from what each binary links, not kept by hand.
RUN cd "$SRC_DIR" && for b in tessera tessera-worker tessera-coordinator; do \
      ldd build/bin/$b | awk '/=> \//{print $3}' | xargs -r realpath | xargs -r dpkg -S 2>/dev/null \
        | cut -d: -f1 | sort -u > build/$b.packages; \
    done

FROM ${BASE_IMAGE} AS runtime-base
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends catatonit \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --create-home --home-dir /var/lib/tessera --uid 10001 tessera

FROM runtime-base AS worker
ARG SRC_DIR=/src
COPY --from=build ${SRC_DIR}/build/tessera-worker.packages /tmp/packages
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $(cat /tmp/packages) \
 && rm -rf /var/lib/apt/lists/* /tmp/packages
COPY --from=build ${SRC_DIR}/build/bin/tessera-worker /usr/local/bin/tessera-worker
USER tessera
WORKDIR /var/lib/tessera
# Prometheus metrics, served only when TESSERA_METRICS_LISTEN (or --metrics-listen) is set.
EXPOSE 9464
# catatonit is PID 1: it forwards SIGTERM to the worker, which returns its lease and exits.
# Settings come from flags or TESSERA_* environment variables (see `tessera-worker --help`).
ENTRYPOINT ["/usr/bin/catatonit", "--", "/usr/local/bin/tessera-worker"]
CMD ["--cache", "/var/lib/tessera/cache"]

FROM runtime-base AS coordinator
ARG SRC_DIR=/src
COPY --from=build ${SRC_DIR}/build/tessera-coordinator.packages /tmp/packages
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $(cat /tmp/packages) \
 && rm -rf /var/lib/apt/lists/* /tmp/packages \
 && mkdir -p /var/lib/tessera/state && chown tessera /var/lib/tessera/state
COPY --from=build ${SRC_DIR}/build/bin/tessera-coordinator /usr/local/bin/tessera-coordinator
USER tessera
WORKDIR /var/lib/tessera
VOLUME /var/lib/tessera/state
# gRPC; 8080 is the HTTP listener (dashboard, /metrics) when TESSERA_HTTP_LISTEN is set.
EXPOSE 7411 8080
ENTRYPOINT ["/usr/bin/catatonit", "--", "/usr/local/bin/tessera-coordinator"]
CMD ["--listen", "0.0.0.0:7411", "--state", "/var/lib/tessera/state"]
