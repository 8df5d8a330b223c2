# Sourced first by the scripts that run for hours. Bash reads a script while it runs it, so an edit
# of the file during a run would change the rest of that run: this re-executes the script, with
# the same arguments, from a private copy in $TMPDIR (removed when the run ends), in the repository
# root. A script started by such a run makes its own copy (the marker is the copy's path).
#
#   [[ ${STAL3D_PRIVATE_COPY:-} == "$0" ]] && lib=$STAL3D_PRIVATE_REPO/scripts/lib || lib=$(dirname "$0")/lib
#   source "$lib/private_copy.sh"
if [[ ${STAL3D_PRIVATE_COPY:-} != "$0" ]]; then
  private_repo="$(cd "$(dirname "$0")/.." && pwd)"
  private_copy=$(mktemp "${TMPDIR:-/tmp}/$(basename "$0" .sh).XXXXXX")
  cp "$0" "$private_copy"
  STAL3D_PRIVATE_COPY="$private_copy" STAL3D_PRIVATE_REPO="$private_repo" exec bash "$private_copy" "$@"
fi
trap 'rm -f "$STAL3D_PRIVATE_COPY"' EXIT
cd "$STAL3D_PRIVATE_REPO"
