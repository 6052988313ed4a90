# exobench for a EUROBENCH benchmarking facility, built from source in two
# stages (the build context is the repository):
#   docker build -f src/batch/deploy/Dockerfile \
#     --build-arg EXOBENCH_COMMIT=$(git rev-parse HEAD) \
#     --build-arg EXOBENCH_VERSION=$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml) \
#     -t exobench .
# The first stage builds with the release profile that CI's `cargo test
# --release` compiles (the image has no .git, so the commit is passed in)
# and lays out the runtime's files in /stage; the second puts them on a
# minimal base (glibc and libgcc_s, no shell, no package manager), run as a
# non-root user. Nothing is fetched at run time.
#
# Not built here: no registry is reachable to pull the builder, and CI
# tests Dockerfile.prebuilt (the same runtime stage, on the binary CI just
# built) instead. tests/suite/containers.rs checks that the two runtime
# stages are the same, line for line.
ARG BUILDER=rust:1.95-slim-bookworm
ARG BASE=gcr.io/distroless/cc-debian12

FROM ${BUILDER} AS build
# DejaVu Sans: the font plotters draws the figures' text with.
RUN apt-get update && apt-get install -y --no-install-recommends fonts-dejavu-core \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
ARG EXOBENCH_COMMIT=unknown
ENV EXOBENCH_COMMIT=$EXOBENCH_COMMIT
COPY Cargo.toml Cargo.lock build.rs ./
COPY src ./src
COPY benches ./benches
COPY tests ./tests
COPY pi_definitions ./pi_definitions
COPY protocols ./protocols
COPY testbeds ./testbeds
RUN cargo build --release --locked --bin exobench
RUN mkdir -p /stage/usr/local/bin /stage/usr/share/fonts/truetype/dejavu /stage/exobench \
    && cp target/release/exobench /stage/usr/local/bin/ \
    && cp /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf /stage/usr/share/fonts/truetype/dejavu/ \
    && cp -r pi_definitions protocols testbeds /stage/exobench/

# The runtime: as Dockerfile.prebuilt from here on, but for the COPY.
FROM ${BASE}
ARG EXOBENCH_VERSION=unknown
ARG EXOBENCH_COMMIT=unknown
LABEL org.opencontainers.image.title="exobench" \
      org.opencontainers.image.version="${EXOBENCH_VERSION}" \
      org.opencontainers.image.revision="${EXOBENCH_COMMIT}"
COPY --from=build /stage/ /
WORKDIR /exobench
# EUROBENCH's entry points: ./run_<pi id>, links to the binary, which
# reads its command from the name it is called by (no shell needed).
RUN ["/usr/local/bin/exobench", "entry-points", "/exobench"]
USER 65532:65532
CMD ["exobench", "--help"]
