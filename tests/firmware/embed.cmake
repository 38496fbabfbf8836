# Writes the bytes of IN as a C source OUT: NAME (64-byte aligned, const, so in flash on the board)
# and NAME_size.
file(READ ${IN} hex HEX)
string(LENGTH "${hex}" n)
math(EXPR bytes "${n} / 2")
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," body "${hex}")
string(REGEX REPLACE "((0x..,){32})" "\\1\n" body "${body}")
file(WRITE ${OUT} "/* generated from ${IN} by tests/firmware/embed.cmake */\n"
  "__attribute__((aligned(64))) const unsigned char ${NAME}[${bytes}] = {\n${body}\n};\n"
  "const unsigned long ${NAME}_size = ${bytes}ul;\n")
