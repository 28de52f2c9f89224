// The parts of the pbac._pbac module (python/module.cc), one function per bound concern.
#pragma once

#include <pybind11/pybind11.h>

namespace pbac::python {

// pbac._pbac.Policy: a trained run's evaluation actions (python/policy.cc).
void BindPolicy(pybind11::module_& m);

}  // namespace pbac::python
