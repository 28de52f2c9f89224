# cmake -DIN=file -DOUT=file.cc -DNAMESPACE=ns -DSYMBOL=name -P EmbedText.cmake
# Writes the bytes of IN as a hex-escaped char array (no raw-string delimiter can collide).
file(READ ${IN} hex HEX)
string(LENGTH "${hex}" n)
math(EXPR size "${n} / 2")
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," body "${hex}")
string(REGEX REPLACE "(([^,]*,){16})" "\\1\n  " body "${body}")
file(WRITE ${OUT}
"// Generated from ${IN} by cmake/EmbedText.cmake; do not edit.\n"
"#include <cstddef>\n"
"namespace ${NAMESPACE} {\n"
"extern const unsigned char ${SYMBOL}[];\n"
"extern const std::size_t ${SYMBOL}_size;\n"
"const unsigned char ${SYMBOL}[] = {\n  ${body}0x00};\n"
"const std::size_t ${SYMBOL}_size = ${size};\n"
"}  // namespace ${NAMESPACE}\n")
