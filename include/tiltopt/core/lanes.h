// Lanes<N>: N doubles that the templated model carries through one evaluation as one scalar,
// so that N runs sharing gait, controller and reference (sampled plants) run in lockstep
// (batched.h). Every operation is the double operation lane by lane, in the same order as
// the scalar code writes it, so each lane computes bit for bit what a double run computes:
// + - * / and sqrt are IEEE operations (correctly rounded, the same under SIMD), and the
// transcendental functions call the same libm functions, one lane at a time (a vector libm
// would round differently). The lanes are a GCC vector, so + - * / are one SIMD instruction per
// register's worth of lanes on values kept in registers (as loops over a double array they
// went through memory: 21 % more instructions per batch, bench_batched under callgrind).
//
// Decisions: Value(x) of a Lanes is the Lanes itself, and comparing two gives a LaneMask, so
// a decision on a value (Clamp, rotor limits, the monitors' minima) is taken lane by lane
// with Select and cannot be taken once for all by mistake (an `if` on a LaneMask does not
// compile). Shared(x) reads a quantity all lanes share (gait parameters) from lane 0.
#pragma once

#include <Eigen/Core>
#include <cassert>
#include <cmath>
#include <cstring>

#include "tiltopt/core/types.h"

namespace tiltopt {

template <int N>
struct LaneMask {
  bool m[N];
  LaneMask() = default;
  explicit LaneMask(bool b) {
    for (int i = 0; i < N; ++i) m[i] = b;
  }
  bool operator[](int i) const { return m[i]; }
  friend LaneMask operator|(const LaneMask& a, const LaneMask& b) {
    LaneMask r;
    for (int i = 0; i < N; ++i) r.m[i] = a.m[i] | b.m[i];
    return r;
  }
  friend LaneMask operator&(const LaneMask& a, const LaneMask& b) {
    LaneMask r;
    for (int i = 0; i < N; ++i) r.m[i] = a.m[i] & b.m[i];
    return r;
  }
};

// A GCC vector of N doubles: one value in registers, whose + - * / are one instruction
// per register's worth of lanes (each lane's IEEE operation); aligned as a double pair so
// that Eigen's fixed-size matrices of Lanes need no over-aligned storage. (The attribute
// does not apply to a typedef that depends on a template parameter, hence one per N.)
template <int N>
struct LanesVector;
#define TILTOPT_LANES_VECTOR(N)                                                        \
  template <>                                                                          \
  struct LanesVector<N> {                                                              \
    typedef double type __attribute__((vector_size(N * sizeof(double)), aligned(16))); \
  };
TILTOPT_LANES_VECTOR(2)
TILTOPT_LANES_VECTOR(4)
TILTOPT_LANES_VECTOR(8)
TILTOPT_LANES_VECTOR(16)
#undef TILTOPT_LANES_VECTOR

template <int N>
struct Lanes {
  using Vector = typename LanesVector<N>::type;
  Vector v;

  Lanes() = default;
  explicit Lanes(double x) : v(x - Vector{}) {}
  double& operator[](int i) { return reinterpret_cast<double*>(&v)[i]; }
  double operator[](int i) const { return v[i]; }

  // True when every lane holds the same bits (then a libm call is made once for all).
  bool Uniform() const {
    for (int i = 1; i < N; ++i) {
      const double a = v[i], b = v[0];  // their bits: -0 and 0 differ, NaNs may agree
      if (std::memcmp(&a, &b, sizeof(double)) != 0) return false;
    }
    return true;
  }

  template <class F>
  static Lanes Map(const Lanes& a, F&& f) {
    Lanes r;
    for (int i = 0; i < N; ++i) r[i] = f(a.v[i]);
    return r;
  }
  template <class F>
  static Lanes Map(const Lanes& a, const Lanes& b, F&& f) {
    Lanes r;
    for (int i = 0; i < N; ++i) r[i] = f(a.v[i], b.v[i]);
    return r;
  }
  // A libm function of one argument: once when the lanes agree (the shared tilt angle and
  // reference time of a batch), else per lane.
  template <class F>
  static Lanes Call(const Lanes& a, F&& f) {
    if (a.Uniform()) return Lanes(f(a.v[0]));
    return Map(a, f);
  }

  static Lanes Of(const Vector& x) {
    Lanes r;
    r.v = x;
    return r;
  }
  Lanes& operator+=(const Lanes& b) { return *this = *this + b; }
  Lanes& operator-=(const Lanes& b) { return *this = *this - b; }
  Lanes& operator*=(const Lanes& b) { return *this = *this * b; }
  Lanes& operator/=(const Lanes& b) { return *this = *this / b; }

  friend Lanes operator-(const Lanes& a) { return Of(-a.v); }
  friend Lanes operator+(const Lanes& a, const Lanes& b) { return Of(a.v + b.v); }
  friend Lanes operator-(const Lanes& a, const Lanes& b) { return Of(a.v - b.v); }
  friend Lanes operator*(const Lanes& a, const Lanes& b) { return Of(a.v * b.v); }
  friend Lanes operator/(const Lanes& a, const Lanes& b) { return Of(a.v / b.v); }
  // With a double on either side: the double broadcast (the same IEEE operation).
  friend Lanes operator+(const Lanes& a, double b) { return a + Lanes(b); }
  friend Lanes operator+(double a, const Lanes& b) { return Lanes(a) + b; }
  friend Lanes operator-(const Lanes& a, double b) { return a - Lanes(b); }
  friend Lanes operator-(double a, const Lanes& b) { return Lanes(a) - b; }
  friend Lanes operator*(const Lanes& a, double b) { return a * Lanes(b); }
  friend Lanes operator*(double a, const Lanes& b) { return Lanes(a) * b; }
  friend Lanes operator/(const Lanes& a, double b) { return a / Lanes(b); }
  friend Lanes operator/(double a, const Lanes& b) { return Lanes(a) / b; }

#define TILTOPT_LANES_COMPARE(op)                                  \
  friend LaneMask<N> operator op(const Lanes& a, const Lanes& b) { \
    LaneMask<N> r;                                                 \
    for (int i = 0; i < N; ++i) r.m[i] = a.v[i] op b.v[i];         \
    return r;                                                      \
  }                                                                \
  friend LaneMask<N> operator op(const Lanes& a, double b) { return a op Lanes(b); }
  TILTOPT_LANES_COMPARE(<)
  TILTOPT_LANES_COMPARE(<=)
  TILTOPT_LANES_COMPARE(>)
  TILTOPT_LANES_COMPARE(>=)
  TILTOPT_LANES_COMPARE(==)
  TILTOPT_LANES_COMPARE(!=)
#undef TILTOPT_LANES_COMPARE
};

template <int N>
inline Lanes<N> Select(const LaneMask<N>& c, const Lanes<N>& a, const Lanes<N>& b) {
  Lanes<N> r;
  for (int i = 0; i < N; ++i) r[i] = c.m[i] ? a.v[i] : b.v[i];
  return r;
}

template <int N>
inline Lanes<N> sqrt(const Lanes<N>& a) {
  return Lanes<N>::Map(a, [](double x) { return std::sqrt(x); });
}
template <int N>
inline Lanes<N> abs(const Lanes<N>& a) {
  return Lanes<N>::Map(a, [](double x) { return std::abs(x); });
}
template <int N>
inline Lanes<N> sin(const Lanes<N>& a) {
  return Lanes<N>::Call(a, [](double x) { return std::sin(x); });
}
template <int N>
inline Lanes<N> cos(const Lanes<N>& a) {
  return Lanes<N>::Call(a, [](double x) { return std::cos(x); });
}
template <int N>
inline Lanes<N> atan(const Lanes<N>& a) {
  return Lanes<N>::Call(a, [](double x) { return std::atan(x); });
}
template <int N>
inline Lanes<N> asin(const Lanes<N>& a) {
  return Lanes<N>::Call(a, [](double x) { return std::asin(x); });
}
template <int N>
inline Lanes<N> atan2(const Lanes<N>& y, const Lanes<N>& x) {
  return Lanes<N>::Map(y, x, [](double a, double b) { return std::atan2(a, b); });
}
// The model's Atan2 (types.h), with its double shortcut, lane by lane.
template <int N>
inline Lanes<N> Atan2(const Lanes<N>& y, const Lanes<N>& x) {
  return Lanes<N>::Map(y, x, [](double a, double b) { return Atan2(a, b); });
}

template <int N>
struct ScalarTraits<Lanes<N>> {
  static const Lanes<N>& Value(const Lanes<N>& x) { return x; }
  static double Shared(const Lanes<N>& x) {
    assert(x.Uniform());
    return x[0];
  }
  static bool Identical(const Lanes<N>& x, const Lanes<N>& y) {
    for (int i = 0; i < N; ++i) {
      if (x[i] != y[i]) return false;
    }
    return true;
  }
  static bool IsPlain(const Lanes<N>& x) { return x.Uniform(); }
};

}  // namespace tiltopt

namespace Eigen {

// Lanes as an Eigen scalar (as ceres::Jet is).
template <int N>
struct NumTraits<tiltopt::Lanes<N>> : GenericNumTraits<double> {
  using Real = tiltopt::Lanes<N>;
  using NonInteger = tiltopt::Lanes<N>;
  using Nested = tiltopt::Lanes<N>;
  using Literal = tiltopt::Lanes<N>;
  enum {
    IsComplex = 0,
    IsInteger = 0,
    IsSigned = 1,
    RequireInitialization = 0,
    // double's costs, so that Eigen unrolls as it does for double (see below).
    ReadCost = 1,
    AddCost = 1,
    MulCost = 1,
  };
  static Real dummy_precision() { return Real(1e-12); }
  static Real epsilon() { return Real(std::numeric_limits<double>::epsilon()); }
};

template <int N, typename BinaryOp>
struct ScalarBinaryOpTraits<tiltopt::Lanes<N>, double, BinaryOp> {
  using ReturnType = tiltopt::Lanes<N>;
};
template <int N, typename BinaryOp>
struct ScalarBinaryOpTraits<double, tiltopt::Lanes<N>, BinaryOp> {
  using ReturnType = tiltopt::Lanes<N>;
};

// Eigen's packets of Lanes: the same packet sizes, half packets, costs and capabilities as
// double's, so that Eigen takes the same decisions for a Lanes expression as for its double
// one (which traversal, which part of a small product goes through which packet and which
// through scalar sums) and so sums in the same order: a Vector4d dot product adds (x0 y0 +
// x2 y2) + (x1 y1 + x3 y3) in packets, a 3x3 times 3 product sums rows 0-1 left to right
// and row 2 as x0 + (x1 + x2). Any other order would round differently from the double run.
// A LanesPacket<N, K> is K consecutive Lanes, mirroring double's packet of K doubles: K = 2
// (SSE2's Packet2d) in the portable build; with AVX (TILTOPT_ARCH, README "Speed") double's
// packet is Packet4d with Packet2d as its half, so Lanes has LanesPacket<N, 4> with
// LanesPacket<N, 2> as its half. Its operations are the Lanes operations element by element,
// its reductions sum as the double packet's (predux below). (Not mirrored: Eigen's fused
// pmadd with FMA; TILTOPT_ARCH builds without FMA.)
namespace internal {

constexpr int kLanesPacket = packet_traits<double>::size;
// AVX-512's Packet8d (-march with AVX-512F) sums in another order and is not mirrored here.
static_assert(kLanesPacket == 2 || kLanesPacket == 4,
              "Lanes mirrors double's Packet2d (SSE2) and Packet4d (AVX); with AVX-512 use "
              "TILTOPT_ARCH=x86-64-v3 (or add -mno-avx512f)");

// The size of double's half packet (Packet2d's half is itself). (From packet_traits, not
// unpacket_traits: a vector type as a template argument loses its attributes, a warning.)
constexpr int kLanesHalfPacket =
    packet_traits<double>::HasHalfPacket ? kLanesPacket / 2 : kLanesPacket;

template <int N, int K>
struct LanesPacket {
  tiltopt::Lanes<N> p[K];

  template <class F>
  static LanesPacket Map(const LanesPacket& a, const LanesPacket& b, F&& f) {
    LanesPacket r;
    for (int k = 0; k < K; ++k) r.p[k] = f(a.p[k], b.p[k]);
    return r;
  }
  friend LanesPacket operator+(const LanesPacket& a, const LanesPacket& b) {
    return Map(a, b, [](const auto& x, const auto& y) { return x + y; });
  }
  friend LanesPacket operator-(const LanesPacket& a, const LanesPacket& b) {
    return Map(a, b, [](const auto& x, const auto& y) { return x - y; });
  }
  friend LanesPacket operator*(const LanesPacket& a, const LanesPacket& b) {
    return Map(a, b, [](const auto& x, const auto& y) { return x * y; });
  }
  friend LanesPacket operator/(const LanesPacket& a, const LanesPacket& b) {
    return Map(a, b, [](const auto& x, const auto& y) { return x / y; });
  }
  friend LanesPacket operator-(const LanesPacket& a) {
    LanesPacket r;
    for (int k = 0; k < K; ++k) r.p[k] = -a.p[k];
    return r;
  }
};

template <int N>
struct packet_traits<tiltopt::Lanes<N>> : default_packet_traits {
  using type = LanesPacket<N, kLanesPacket>;
  using half = LanesPacket<N, kLanesHalfPacket>;
  enum {
    Vectorizable = packet_traits<double>::Vectorizable,
    AlignedOnScalar = 1,
    size = kLanesPacket,
    HasHalfPacket = packet_traits<double>::HasHalfPacket,
    HasAdd = packet_traits<double>::HasAdd,
    HasSub = packet_traits<double>::HasSub,
    HasMul = packet_traits<double>::HasMul,
    HasNegate = packet_traits<double>::HasNegate,
    HasAbs = packet_traits<double>::HasAbs,
    HasAbs2 = packet_traits<double>::HasAbs2,
    HasDiv = packet_traits<double>::HasDiv,
    HasSqrt = packet_traits<double>::HasSqrt,
    HasConj = packet_traits<double>::HasConj,
    // Not provided (a model expression using them would not compile):
    HasMin = 0,
    HasMax = 0,
    HasSetLinear = 0,
    HasBlend = 0,
    HasCmp = 0,
    HasRsqrt = 0,
    HasExp = 0,
    HasLog = 0,
    HasFloor = 0,
    HasCeil = 0,
    HasRound = 0,
    HasRint = 0,
  };
};
template <int N, int K>
struct unpacket_traits<LanesPacket<N, K>> {
  static_assert(K == kLanesPacket || K == kLanesHalfPacket, "not one of double's packets");
  using type = tiltopt::Lanes<N>;
  using half = LanesPacket<N, kLanesHalfPacket>;  // also the half's half, as for Packet2d
  using integer_packet = void;
  enum {
    size = K,
    // double's (Packet2d Aligned16, Packet4d Aligned32), for the same decisions; pload and
    // ploadu are the same here.
    alignment = K * sizeof(double),
    vectorizable = true,
    masked_load_available = false,
    masked_store_available = false,
  };
};

template <int N, int K>
void pstore(tiltopt::Lanes<N>* to, const LanesPacket<N, K>& from) {
  for (int k = 0; k < K; ++k) to[k] = from.p[k];
}
template <int N, int K>
void pstoreu(tiltopt::Lanes<N>* to, const LanesPacket<N, K>& from) {
  pstore(to, from);
}
template <int N, int K>
LanesPacket<N, K> pabs(const LanesPacket<N, K>& a) {
  LanesPacket<N, K> r;
  for (int k = 0; k < K; ++k) r.p[k] = tiltopt::abs(a.p[k]);
  return r;
}
template <int N, int K>
LanesPacket<N, K> psqrt(const LanesPacket<N, K>& a) {
  LanesPacket<N, K> r;
  for (int k = 0; k < K; ++k) r.p[k] = tiltopt::sqrt(a.p[k]);
  return r;
}
// The horizontal sum in the order of double's predux: SSE2's Packet2d adds a0 + a1, AVX's
// Packet4d adds its halves first, (a0 + a2) + (a1 + a3).
template <int N, int K>
tiltopt::Lanes<N> LanesPredux(const LanesPacket<N, K>& a) {
  static_assert(K == 2 || K == 4, "predux mirrors Packet2d and Packet4d");
  if constexpr (K == 2) {
    return a.p[0] + a.p[1];
  } else {
    return (a.p[0] + a.p[2]) + (a.p[1] + a.p[3]);
  }
}

// The functions Eigen calls with the packet type named (pload<Packet>(...)): full
// specializations per lane count and packet size.
#define TILTOPT_LANES_PACKET(N, K)                                                    \
  template <>                                                                         \
  inline LanesPacket<N, K> pload<LanesPacket<N, K>>(const tiltopt::Lanes<N>* from) {  \
    LanesPacket<N, K> r;                                                              \
    for (int k = 0; k < K; ++k) r.p[k] = from[k];                                     \
    return r;                                                                         \
  }                                                                                   \
  template <>                                                                         \
  inline LanesPacket<N, K> ploadu<LanesPacket<N, K>>(const tiltopt::Lanes<N>* from) { \
    return pload<LanesPacket<N, K>>(from);                                            \
  }                                                                                   \
  template <>                                                                         \
  inline LanesPacket<N, K> pset1<LanesPacket<N, K>>(const tiltopt::Lanes<N>& a) {     \
    LanesPacket<N, K> r;                                                              \
    for (int k = 0; k < K; ++k) r.p[k] = a;                                           \
    return r;                                                                         \
  }                                                                                   \
  template <>                                                                         \
  inline tiltopt::Lanes<N> pfirst<LanesPacket<N, K>>(const LanesPacket<N, K>& a) {    \
    return a.p[0];                                                                    \
  }                                                                                   \
  template <>                                                                         \
  inline tiltopt::Lanes<N> predux<LanesPacket<N, K>>(const LanesPacket<N, K>& a) {    \
    return LanesPredux(a);                                                            \
  }
#ifdef EIGEN_VECTORIZE_AVX
#define TILTOPT_LANES_PACKETS(N) \
  TILTOPT_LANES_PACKET(N, 2)     \
  TILTOPT_LANES_PACKET(N, 4)
#else
#define TILTOPT_LANES_PACKETS(N) TILTOPT_LANES_PACKET(N, 2)
#endif
TILTOPT_LANES_PACKETS(2)
TILTOPT_LANES_PACKETS(4)
TILTOPT_LANES_PACKETS(8)
TILTOPT_LANES_PACKETS(16)
#undef TILTOPT_LANES_PACKETS
#undef TILTOPT_LANES_PACKET

}  // namespace internal
}  // namespace Eigen
