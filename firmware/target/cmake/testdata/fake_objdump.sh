#!/bin/sh
# Stands in for objdump in the tests of check_integer_only.cmake: prints its last argument, a text
# file of objdump -d lines, as objdump would disassemble an ELF's function.
for last; do :; done
cat "$last"
