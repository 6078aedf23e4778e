#!/usr/bin/env bash
# Build the container images of the rules (containers/<family>.Dockerfile, generated from uv.lock
# by envs/generate.py) with podman, from a local base: no image registry is needed, only Debian's
# archive and PyPI.
#
#   containers/build.sh [FAMILY...]         # the base, then the images (default: all five)
#   containers/build.sh --cache DIR [FAMILY...]
#        # keep the base's root file system (DIR/base-bookworm.tar) and each family's wheels
#        # (DIR/wheels) in DIR, and build the images from those wheels with pip offline: a second
#        # build (after podman's storage was emptied, too) downloads only what changed
#   containers/build.sh --sif DIR [FAMILY...]
#        # also convert each image for `snakemake --sdm apptainer --apptainer-prefix DIR`
#        # (needs apptainer): DIR/<md5 of the image's docker:// URL>.simg is where
#        # Snakemake looks for the image of a `container:` directive before it pulls one
#   containers/build.sh --list              # family, image, the rules' URL, its .simg name
#
# The base, localhost/capture4d/base:bookworm, is a Debian 12 root made with mmdebstrap
# (minbase, Python 3.11 with venv) and imported into podman; each Dockerfile installs its
# family's pinned wheels (uv.lock's closure) into /opt/capture4d on top. Run as root.
# PODMAN_OPTS goes to every `podman build` and `podman run`, for machines that need it (on a
# sandbox without CAP_SYS_RESOURCE and with hybrid cgroups: runc and lower ulimits).
set -euo pipefail
cd "$(dirname "$0")/.."

VERSION=$(sed -n 's/^VERSION = "\(.*\)"$/\1/p' rules/common.smk)
BASE=localhost/capture4d/base:bookworm
mapfile -t FAMILIES < <(for f in containers/*.Dockerfile; do basename "$f" .Dockerfile; done)
MIRROR=${DEBIAN_MIRROR:-http://deb.debian.org/debian}
CERTS=/etc/ssl/certs/ca-certificates.crt  # the host's store (a site's own CA included), as ./run trusts
read -ra podman_opts <<<"${PODMAN_OPTS:-}"

url() { echo "docker://capture4d/$1:$VERSION"; }  # as rules/common.smk's CONTAINER writes it
simg() { echo "$(printf %s "$(url "$1")" | md5sum | cut -d' ' -f1).simg"; }
pins() { sed -n 's/^ *\([A-Za-z0-9_.-]*==[^ ]*\).*/\1/p' "containers/$1.Dockerfile"; }

sif=
cache=
while (($#)); do
  case $1 in
    --list)
      for family in "${FAMILIES[@]}"; do
        echo "$family localhost/capture4d/$family:$VERSION $(url "$family") $(simg "$family")"
      done
      exit 0 ;;
    --sif)
      sif=$(mkdir -p "$2" && cd "$2" && pwd)
      command -v apptainer >/dev/null || { echo "$0: --sif needs apptainer" >&2; exit 1; }
      shift 2 ;;
    --cache)
      cache=$(mkdir -p "$2/wheels" && cd "$2" && pwd)
      shift 2 ;;
    *) break ;;
  esac
done
families=("$@")
((${#families[@]})) || families=("${FAMILIES[@]}")
for tool in podman mmdebstrap; do
  command -v "$tool" >/dev/null || { echo "$0: $tool not found (apt-get install podman mmdebstrap)" >&2; exit 1; }
done

if ! podman image exists "$BASE"; then
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
  tar=$work/base.tar
  [[ -n $cache ]] && tar=$cache/base-bookworm.tar
  if [[ ! -s $tar ]]; then
    echo "build.sh: $BASE from $MIRROR (mmdebstrap)" >&2
    mmdebstrap --quiet --format=tar --variant=minbase --include=python3.11,python3.11-venv,ca-certificates \
      bookworm "$tar.part" "$MIRROR"
    mv "$tar.part" "$tar"
  fi
  podman import --quiet --change 'CMD ["/bin/bash"]' "$tar" "$BASE" >/dev/null
fi

for family in "${families[@]}"; do
  image=localhost/capture4d/$family:$VERSION
  offline=()
  if [[ -n $cache ]]; then
    # The family's wheels, fetched once by pip in the base (the image's own Python and platform).
    stamp=$cache/wheels/$family.pins
    if ! cmp -s <(pins "$family") "$stamp"; then
      echo "build.sh: the wheels of $family into $cache/wheels" >&2
      podman run --rm "${podman_opts[@]}" --network host --volume "$CERTS:$CERTS:ro" \
        --volume "$cache/wheels:/wheels" "$BASE" sh -c \
        "python3.11 -m venv /tmp/pip && /tmp/pip/bin/pip download -q --cert $CERTS --no-deps --dest /wheels $(pins "$family" | tr '\n' ' ')"
      pins "$family" >"$stamp"
    fi
    offline=(--volume "$cache/wheels:/wheels:ro" --build-arg PIP_FIND_LINKS=/wheels --build-arg PIP_NO_INDEX=1)
  fi
  echo "build.sh: $image" >&2
  # Host networking: apt and pip reach the archive and PyPI without a container network.
  podman build "${podman_opts[@]}" --network host --build-arg "BASE=$BASE" \
    --volume "$CERTS:$CERTS:ro" --build-arg "PIP_CERT=$CERTS" "${offline[@]}" \
    -f "containers/$family.Dockerfile" -t "$image" containers
  if [[ -n $sif ]]; then
    podman save --format docker-archive -o "$sif/$family.tar" "$image"
    apptainer build --force "$sif/$(simg "$family")" "docker-archive://$sif/$family.tar"
    rm -f "$sif/$family.tar"
  fi
done
