// SparseLdl behind MA27's calling sequence, registered with Ipopt's HSL loader (LSL_setMA27), so
// that Ipopt's own MA27 interface (linear_solver ma27) drives it: analysis (MA27AD), factorization
// with the inertia (MA27BD, INFO(15) the negative pivots), solves (MA27CD). Debian's Ipopt has no
// HSL code of its own; nothing of HSL's is used or imitated beyond the argument lists.
//
// State: MA27 keeps its factors in the caller's arrays; SparseLdl keeps its own, so the arrays
// carry a pointer instead: MA27AD writes it into IKEEP (3 n integers, kept by Ipopt from analysis
// to factorization), MA27BD copies it into IW (kept from factorization to solve). The analyses are
// cached per thread by pattern: Ipopt analyses again at the start of every run (solver.cpp runs it
// two or three times per solve) and stride train runs one solver per thread.
#include "ma27_shim.hpp"

#include "stride/nlp/sparse_ldl.hpp"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <memory>
#include <mutex>
#include <vector>

extern "C" {
typedef void (*ma27ad_t)(int*, int*, const int*, const int*, int*, int*, int*, int*, int*, int*,
                         int*, double*, int*, double*);
typedef void (*ma27bd_t)(int*, int*, const int*, const int*, double*, int*, int*, int*, int*, int*,
                         int*, int*, int*, double*, int*);
typedef void (*ma27cd_t)(int*, double*, int*, int*, int*, double*, int*, double*, int*, int*, int*,
                         double*);
typedef void (*ma27id_t)(int*, double*);
void LSL_setMA27(ma27ad_t ma27ad, ma27bd_t ma27bd, ma27cd_t ma27cd, ma27id_t ma27id);
}

namespace stride::nlp {

namespace {

// The analyses this thread made, newest last; a handful of patterns at most (one per problem
// and Hessian kind a thread solves), the oldest dropped beyond that.
constexpr size_t kCachedPatterns = 8;
thread_local std::vector<std::unique_ptr<SparseLdl>> cache;


void store(int* where, SparseLdl* ldl) {
  const std::uintptr_t p = reinterpret_cast<std::uintptr_t>(ldl);
  std::memcpy(where, &p, sizeof p);
}
SparseLdl* load(const int* where) {
  std::uintptr_t p;
  std::memcpy(&p, where, sizeof p);
  return reinterpret_cast<SparseLdl*>(p);
}

// CNTL(1) is MA27's pivot threshold; here it sets the floor under the pivots' magnitude instead
// (Ipopt raises it, ma27_pivtol up to ma27_pivtolmax, when its iterative refinement fails).
double pivot_floor(double pivtol) { return std::clamp(pivtol, 1e-14, 1e-2) * 1e-6; }

void ma27id(int* icntl, double* cntl) {
  std::fill(icntl, icntl + 30, 0);
  std::fill(cntl, cntl + 5, 0.0);
  cntl[0] = 1e-8;
}

void ma27ad(int* n, int* nz, const int* irn, const int* icn, int* /*iw*/, int* /*liw*/, int* ikeep,
            int* /*iw1*/, int* nsteps, int* /*iflag*/, int* /*icntl*/, double* /*cntl*/, int* info,
            double* ops) {
  std::fill(info, info + 20, 0);
  SparseLdl* ldl = nullptr;
  for (auto& cached : cache) {
    if (cached->same_pattern(*n, *nz, irn, icn)) ldl = cached.get();
  }
  if (!ldl) {
    try {
      if (cache.size() >= kCachedPatterns) cache.erase(cache.begin());
      cache.push_back(std::make_unique<SparseLdl>(*n, *nz, irn, icn, true));
      ldl = cache.back().get();
    } catch (const std::exception&) {
      info[0] = 1;  // Ipopt reports MA27AD's error and stops the run
      return;
    }
  }
  store(ikeep, ldl);
  info[4] = *nz;  // NRLNEC: the values array need only hold the matrix
  info[5] = 4;    // NIRNEC: IW holds the pointer
  *nsteps = 1;
  *ops = ldl->flops();
}

void ma27bd(int* /*n*/, int* /*nz*/, const int* /*irn*/, const int* /*icn*/, double* a, int* /*la*/,
            int* iw, int* /*liw*/, int* ikeep, int* /*nsteps*/, int* maxfrt, int* /*iw1*/,
            int* /*icntl*/, double* cntl, int* info) {
  std::fill(info, info + 20, 0);
  SparseLdl* ldl = load(ikeep);
  ldl->factor(a, pivot_floor(cntl[0]));
  store(iw, ldl);
  *maxfrt = 1;
  info[14] = ldl->negative_pivots();
  // Floored pivots: MA27's "rank deficient" warning, which Ipopt takes for a singular matrix.
  if (ldl->floored_pivots() > 0) info[0] = 3;
}

void ma27cd(int* /*n*/, double* /*a*/, int* /*la*/, int* iw, int* /*liw*/, double* /*w*/,
            int* /*maxfrt*/, double* rhs, int* /*iw1*/, int* /*nsteps*/, int* /*icntl*/,
            double* /*cntl*/) {
  load(iw)->solve(rhs);
}

}  // namespace

void register_sparse_ldl() {
  static std::once_flag once;
  std::call_once(once, [] { LSL_setMA27(ma27ad, ma27bd, ma27cd, ma27id); });
}

}  // namespace stride::nlp
