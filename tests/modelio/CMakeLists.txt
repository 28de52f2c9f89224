pbac_add_test(modelio_safetensors_test SRCS safetensors_test.cc DEPS pbac::modelio pbac::train ZLIB::ZLIB LABELS modelio)
