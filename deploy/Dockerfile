# The atoc services' image, built without a registry (deploy/build-images.sh; docs/deploy.md).
#
# The build context, staged by deploy/build-images.sh, holds a root filesystem (rootfs/): the binaries in
# /usr/local/bin (atoc, agent, world-sim, compute-node), the shared libraries `ldd` lists and
# the dynamic loader at their paths, and an /etc/passwd and /etc/group naming the user `atoc`
# (uid 10001). On `scratch` (the default: nothing to pull) that is the whole image, with no
# shell: commands and healthchecks are exec form. Where a registry exists the same files go on
# top of a base image: `ATOC_BASE=debian:bookworm-slim deploy/build-images.sh`.
ARG BASE=scratch
FROM ${BASE}
COPY rootfs/ /
# Where compose's secure profile keeps the certificates (a volume, written by `atoc certs`).
COPY --chown=10001:10001 certs/ /var/lib/atoc/certs/
USER 10001
# `docker run atoc:local` alone describes itself; compose names the binary to run.
CMD ["/usr/local/bin/atoc", "--help"]
