#!/bin/sh
# Stands in for nm in the tests of check_symbols.cmake: prints its last argument, a text file of
# nm lines, as nm would print an ELF's symbols.
for last; do :; done
cat "$last"
