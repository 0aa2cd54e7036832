# The image `deploy/kubernetes-bench.yaml` names (`pomona:latest`): the headless
# pomona with its assets/ and scenes/ in /pomona, on Debian. Build and push (README, The bench):
#   podman build -f Containerfile -t pomona:latest --build-arg POMONA_GIT_REV="$(deploy/git-rev.sh)" .
#   podman tag pomona:latest REGISTRY/pomona:latest && podman push REGISTRY/pomona:latest
# (`docker build -f Containerfile ...` works the same). The steps are deploy/build-image.sh's,
# which `.ci/run` also runs on the plain machine.
FROM docker.io/library/rust:1.95-slim-bookworm AS build
# The revision the bench's manifests carry (the build context has no .git): without it,
# "unknown", and shards from different images could not be told apart.
ARG POMONA_GIT_REV=unknown
WORKDIR /src
COPY . .
RUN bash deploy/build-image.sh /pomona

FROM docker.io/library/debian:bookworm-slim
COPY --from=build /pomona /pomona
ENV PATH=/pomona/bin:$PATH
WORKDIR /pomona
ENTRYPOINT ["pomona"]
CMD ["--help"]
