#!/bin/sh
# Builds wrapper/tests/fv_corpus_driver.cpp with the shim's sources under
# AddressSanitizer and UndefinedBehaviorSanitizer, then runs it on the files given.
#
#   scripts/shim_sanitize.sh OUT_BINARY [FILE.vdb ...]
#
# Any memory error or undefined behaviour inside the shim aborts with a report
# (exit status non-zero). tests/vdb_corrupt.rs runs it on the damaged-file corpus
# (test shim_under_sanitizers_reads_the_corpus). The sanitizers instrument the
# shim only: OpenVDB itself is the system library, uninstrumented.
# CXX (default g++, whose ASan runtime Debian installs with it; else clang++) and FUMEE_SANITIZE (default address,undefined)
# can be overridden.
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
out=$1
shift
cxx=${CXX:-}
if [ -z "$cxx" ]; then
    if command -v g++ >/dev/null 2>&1; then cxx=g++; else cxx=clang++; fi
fi
san=${FUMEE_SANITIZE:-address,undefined}
src="$here/wrapper/fumee_vdb.cpp $here/wrapper/fumee_vdb_check.cpp $here/wrapper/tests/fv_corpus_driver.cpp"
newest=$(ls -t $src "$here/wrapper/fumee_vdb.h" "$here/wrapper/fumee_vdb_check.h" "$0" | head -n 1)
if [ ! -x "$out" ] || [ "$newest" -nt "$out" ]; then
    mkdir -p "$(dirname "$out")"
    # shellcheck disable=SC2086
    $cxx -std=c++17 -O1 -g -fno-omit-frame-pointer -fsanitize="$san" -fno-sanitize-recover=all \
        -Wno-deprecated-declarations -I"$here/wrapper" $src \
        -lopenvdb -ltbb -lImath -lblosc -lz -o "$out.tmp"
    mv "$out.tmp" "$out"
fi
if [ $# -gt 0 ]; then
    ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0:exitcode=99} \
    UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1:exitcode=98} \
        "$out" "$@"
fi
