// Registers SparseLdl with Ipopt's HSL loader as MA27 (ma27_shim.cpp): afterwards Ipopt's
// linear_solver "ma27" runs it. Idempotent and thread-safe.
#pragma once

namespace stride::nlp {
void register_sparse_ldl();
}
