# The amb-hil image that hil/k8s-sweep.yaml runs (`image: amb-hil:latest`):
#
#   podman build -t amb-hil:latest -f Containerfile .     (or: docker build -t amb-hil:latest .)
#   podman run --rm amb-hil:latest modes --rig hil/rsm.toml
#
# Two stages: the release binary is built in the Rust image, and only the binary, the rigs
# (hil/) and the databases (dbc/) go into a slim Debian runtime, in /opt/amb-hil (the Job's
# working directory), run by an unprivileged user. The sweeps folder is that user's, for the
# Job's shared volume (mount it there; give the pod an fsGroup of 10001 where the storage
# needs one). CAN needs the host's network namespace and is not this image's use: it runs
# the offline studies (sweep, simulate, modes, case-study, stability).
# tests/containerfile.rs checks this file against the Job (and builds it where a container
# runtime and the base images can be had).

FROM docker.io/library/rust:1-slim-bookworm AS build
WORKDIR /src
# The whole tree but what .dockerignore leaves out (target/, .git/): the manifest names
# benches, examples and tests, and the plots embed assets/fonts.
COPY . .
RUN cargo build --release --locked --bin amb-hil && cargo build --release --locked -p amb-fmu

FROM docker.io/library/debian:bookworm-slim AS runtime
RUN useradd --system --uid 10001 --user-group --home-dir /opt/amb-hil --no-create-home amb-hil
COPY --from=build /src/target/release/amb-hil /usr/local/bin/amb-hil
# `amb-hil fmu` packs this library into every FMU; it finds it in PREFIX/lib/amb-hil.
COPY --from=build /src/target/release/libamb_fmu.so /usr/local/lib/amb-hil/libamb_fmu.so
WORKDIR /opt/amb-hil
COPY hil hil
COPY dbc dbc
RUN mkdir sweeps && chown amb-hil:amb-hil sweeps
USER amb-hil:amb-hil
ENTRYPOINT ["/usr/local/bin/amb-hil"]
CMD ["--help"]
