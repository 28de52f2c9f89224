# Kernel tests: every fast path against kernels/ref, gradients against finite differences.
file(GLOB PBAC_KERNEL_TEST_LISTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(list ${PBAC_KERNEL_TEST_LISTS})
  include(${list})
endforeach()
