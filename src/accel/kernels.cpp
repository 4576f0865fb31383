// The kernels Accel binds, compiled here once (PT_ACCEL_KERNELS in accel.hpp).
#define PT_ACCEL_KERNELS_HERE
#include "accel/accel.hpp"

namespace pt {

PT_ACCEL_ALL_KERNELS(template)

}  // namespace pt
