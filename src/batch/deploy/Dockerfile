# exobench for a EUROBENCH benchmarking facility:
#   docker build -f src/batch/deploy/Dockerfile --build-arg EXOBENCH_COMMIT=$(git rev-parse HEAD) -t exobench .
#   docker run --rm -v $PWD/in:/in -v $PWD/out:/out exobench ./run_pi_phase_accuracy /in/subject_01_cond_02_run_01_phase.csv /out
#   docker run --rm -v $PWD/subs:/in:ro -v $PWD/out:/out exobench exobench batch /in --out /out
# Two stages: the build (the release profile that CI's `cargo test --release`
# compiles; pass --build-arg EXOBENCH_COMMIT=$(git rev-parse HEAD), as the
# image has no .git), then a slim
# image with the binary, the definitions, protocols and testbeds, run as a
# non-root user. Nothing is fetched at run time.

FROM rust:1.95-slim-bookworm AS build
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

FROM debian:bookworm-slim
# A font for the report's figures (plotters renders text with it).
RUN apt-get update && apt-get install -y --no-install-recommends fonts-dejavu-core \
    && rm -rf /var/lib/apt/lists/*
RUN useradd --create-home --uid 10001 exobench
COPY --from=build /src/target/release/exobench /usr/local/bin/exobench
WORKDIR /exobench
COPY pi_definitions ./pi_definitions
COPY protocols ./protocols
COPY testbeds ./testbeds
COPY src/batch/deploy/run_pi src/batch/deploy/install_run_pi.sh ./deploy/
RUN sh deploy/install_run_pi.sh /exobench pi_definitions
USER exobench
CMD ["exobench", "--help"]
