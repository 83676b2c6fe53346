#!/usr/bin/env bash
# Builds the atoc services' container image without a registry (docs/deploy.md): the release
# binaries, a root filesystem staged under target/ (the binaries with their debug info
# stripped, the shared libraries `ldd` lists, the dynamic loader, a non-root user), and
# `docker build` of deploy/Dockerfile on it. Run from anywhere in a clone:
#
#   deploy/build-images.sh
#   docker-compose -f deploy/compose.yaml up --exit-code-from world-sim
#
# Environment:
#   ATOC_PROFILE  cargo profile directory of the binaries (default release). `release` runs
#                 `cargo build --release --workspace --bins` first; any other (e.g. `debug`,
#                 what `cargo test` built) uses the binaries already in target/<profile>.
#   ATOC_IMAGE    image tag (default atoc:local; compose reads the same variable).
#   ATOC_BASE     base image (default scratch: nothing to pull). Where a registry exists,
#                 e.g. debian:bookworm-slim: the same files go on top of it.
#   CARGO_TARGET_DIR  as for cargo (default <clone>/target).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
profile=${ATOC_PROFILE:-release}
image=${ATOC_IMAGE:-atoc:local}
base=${ATOC_BASE:-scratch}
target_dir=${CARGO_TARGET_DIR:-$root/target}
bins=(atoc agent world-sim compute-node)
uid=10001

say() { echo "build-images: $*" >&2; }
die() {
    say "error: $*"
    exit 1
}

for tool in docker ldd objcopy realpath; do
    command -v "$tool" >/dev/null || die "$tool not found"
done
case $profile in
    '' | */* | . | ..) die "ATOC_PROFILE must be a profile directory name, got '$profile'" ;;
esac

if [[ $profile == release ]]; then
    say "cargo build --release --workspace --bins"
    (cd "$root" && cargo build --release --workspace --bins)
else
    say "using the $profile binaries already built in $target_dir/$profile (no cargo build)"
fi
bin_dir=$target_dir/$profile
for b in "${bins[@]}"; do
    [[ -x $bin_dir/$b ]] || die "$bin_dir/$b not found: build it first (cargo build --workspace --bins${profile:+ --profile $profile})"
done

# One staging directory per profile, one build at a time (the tests and a user may overlap).
mkdir -p "$target_dir/atoc-image"
exec 9>"$target_dir/atoc-image/.lock"
command -v flock >/dev/null && flock 9
# The build context: rootfs/ (copied to /) and certs/, an empty directory the image gives to
# the user atoc, so that a volume mounted there (compose's secure profile) is theirs to write.
stage=$target_dir/atoc-image/$profile
rootfs=$stage/rootfs
rm -rf "$stage"
mkdir -p "$stage/certs"
mkdir -p "$rootfs/usr/local/bin" "$rootfs/etc" "$rootfs/tmp"
chmod 1777 "$rootfs/tmp"

# The binaries, without their debug info (symbols stay: panics still name functions).
for b in "${bins[@]}"; do
    objcopy --strip-debug "$bin_dir/$b" "$rootfs/usr/local/bin/$b"
    chmod 0755 "$rootfs/usr/local/bin/$b"
done

# Every shared library `ldd` lists, and the loader, at the paths the binaries name. A library
# is copied (dereferenced) into its directory's canonical path; when the binaries name it
# through a symlinked top-level directory (merged /usr: /lib -> usr/lib, /lib64 -> usr/lib64)
# the same symlink is staged, so the image resolves the same paths as this host. Nothing is
# ever written through a staged symlink.
libs=()
for b in "${bins[@]}"; do
    if ! out=$(ldd "$rootfs/usr/local/bin/$b" 2>&1); then
        # A static binary needs nothing; anything else is an error.
        grep -q -e 'not a dynamic executable' -e 'statically linked' <<<"$out" && continue
        die "ldd $b: $out"
    fi
    if grep -q 'not found' <<<"$out"; then die "ldd $b: a library is missing: $out"; fi
    while read -r lib; do libs+=("$lib"); done < <(
        awk '$2 == "=>" && $3 ~ /^\// { print $3 } $1 ~ /^\// { print $1 }' <<<"$out"
    )
done
mapfile -t libs < <(printf '%s\n' "${libs[@]}" | sort -u | grep .)
for lib in "${libs[@]}"; do
    dir=$(dirname "$lib")
    canon=$(realpath "$dir")
    mkdir -p "$rootfs$canon"
    cp -L "$lib" "$rootfs$canon/$(basename "$lib")"
    if [[ $canon != "$dir" ]]; then
        # e.g. dir /lib/x86_64-linux-gnu: its top /lib is a symlink to usr/lib.
        top=/$(cut -d/ -f2 <<<"$dir")
        [[ -L $top && $(realpath "$top")${dir#"$top"} == "$canon" ]] ||
            die "$lib: its directory $dir is a symlink this script cannot stage (only top-level ones are)"
        [[ -L $rootfs$top ]] || ln -s "$(readlink "$top")" "$rootfs$top"
    fi
done
say "libraries: ${libs[*]:-none (static binaries)}"

# A non-root user for `USER 10001` (and for names in `ps`, file listings).
cat >"$rootfs/etc/passwd" <<EOF
root:x:0:0:root:/root:/sbin/nologin
atoc:x:$uid:$uid:atoc:/nonexistent:/sbin/nologin
EOF
cat >"$rootfs/etc/group" <<EOF
root:x:0:
atoc:x:$uid:
EOF

revision=$(git -C "$root" rev-parse --short HEAD 2>/dev/null || echo unknown)
say "docker build -t $image (base $base, profile $profile)"
docker build -t "$image" -f "$root/deploy/Dockerfile" \
    --build-arg "BASE=$base" \
    --label "org.opencontainers.image.revision=$revision" \
    --label "atoc.profile=$profile" \
    "$stage"

# The image runs here: loader, libraries and user are in place.
docker run --rm --network none "$image" /usr/local/bin/atoc --version >/dev/null ||
    die "the image $image does not run /usr/local/bin/atoc"

size=$(docker image inspect -f '{{.Size}}' "$image")
say "image $image: $size bytes ($(awk -v s="$size" 'BEGIN { printf "%.1f MB", s / 1e6 }'))"
