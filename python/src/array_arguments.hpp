#pragma once
// Array arguments of the bindings: anything numpy turns into a real float64 array (lists, tuples,
// float32, integers, any memory or byte order) is accepted and converted once; anything else
// (strings, complex, objects, None) is rejected with a message naming the argument, the expected
// shape and the received dtype and shape.
//
// A binding takes `ArrayLike` (any Python object, typed numpy.typing.ArrayLike in the stub) and
// converts it in its body with vectorArg / matrixArg, which know the argument's name: nanobind's
// own overload error ("incompatible function arguments") names none.
//
// Cost: a C-contiguous float64 numpy array (what the library itself returns) is read in place, as
// nanobind's Eigen caster did: one buffer import, no copy. Anything else goes through
// numpy.asarray (a few microseconds) once per call.

#include <bimanual/errors.hpp>
#include <bimanual/status.hpp>

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <Eigen/Core>

#include <cmath>
#include <optional>
#include <string>
#include <vector>

namespace bimanual::python {

/// An argument of the wrong type (a str for a number, None for a system, complex values):
/// raised as bimanual.ArgumentTypeError, an InvalidArgumentError that is also a TypeError.
class ArgumentTypeError : public InvalidArgument {
 public:
  using InvalidArgument::InvalidArgument;
};

/// An array argument exactly as Python gave it; converted by vectorArg / matrixArg.
struct ArrayLike {
  nanobind::handle object;
};

}  // namespace bimanual::python

namespace nanobind::detail {
template <>
struct type_caster<bimanual::python::ArrayLike> {
  NB_TYPE_CASTER(bimanual::python::ArrayLike, const_name("numpy.typing.ArrayLike"))
  bool from_python(handle src, uint8_t, cleanup_list*) noexcept {
    value.object = src;
    return true;
  }
  static handle from_cpp(const bimanual::python::ArrayLike& a, rv_policy, cleanup_list*) noexcept {
    return a.object.inc_ref();
  }
};
/// None reaches the caster, so that the binding's message names the argument.
template <>
struct has_arg_defaults<bimanual::python::ArrayLike> : std::true_type {};
}  // namespace nanobind::detail

namespace bimanual::python {

using F64Array = nanobind::ndarray<const double, nanobind::c_contig, nanobind::device::cpu>;

namespace detail {

inline std::string shapeText(Eigen::Index n0, Eigen::Index n1, int ndim) {
  auto dim = [](Eigen::Index n) { return n < 0 ? std::string("n") : std::to_string(n); };
  if (ndim == 0) return "()";
  if (ndim == 1) return "(" + dim(n0) + ",)";
  return "(" + dim(n0) + ", " + dim(n1) + ")";
}

/// "dtype float64, shape (3, 3)" of a numpy array.
inline std::string describeArray(nanobind::handle a) {
  namespace nb = nanobind;
  const nb::object dtype = a.attr("dtype"), shape = a.attr("shape");
  return "dtype " + std::string(nb::str(dtype).c_str()) + ", shape " +
         std::string(nb::str(shape).c_str());
}

/// What the caller passed, for a message: the array's dtype and shape, preceded by a short repr
/// when it was not a numpy array.
inline std::string describeValue(nanobind::handle x, nanobind::handle a) {
  namespace nb = nanobind;
  if (x.is_none()) return "None";
  std::string text;
  if (!nb::hasattr(x, "__array_interface__")) {
    text = nb::repr(x).c_str();
    if (text.size() > 60) text = text.substr(0, 57) + "...";
    if (!a.is_valid()) return text;
    return text + " (" + describeArray(a) + ")";
  }
  return describeArray(a);
}

/// The float64 C-contiguous values of `x` with `ndim` dimensions; throws InvalidArgument
/// "NAME: expected EXPECTED, got RECEIVED" otherwise.
inline F64Array floatValues(nanobind::handle x, const char* name, int ndim,
                            const std::string& expected) {
  namespace nb = nanobind;
  using namespace nanobind::literals;
  F64Array array;
  auto fail = [&](const std::string& received) {
    return InvalidArgument(std::string(name) + ": expected " + expected + ", got " + received);
  };
  // Fast path: a C-contiguous float64 array in native byte order, read in place.
  if (!x.is_none() && nb::try_cast(x, array, false)) {
    if (array.ndim() == static_cast<size_t>(ndim)) return array;
    throw fail(describeArray(x));
  }
  static nb::handle numpy = nb::module_::import_("numpy").release();
  nb::object a;
  try {
    a = numpy.attr("asarray")(x);
  } catch (const nb::python_error&) {
    throw ArgumentTypeError(std::string(name) + ": expected " + expected + ", got " +
                            describeValue(x, nb::handle()) +
                            ", which numpy cannot convert to an array");
  }
  const std::string kind = nb::cast<std::string>(a.attr("dtype").attr("kind"));
  if (x.is_none() || kind.size() != 1 || std::string("biuf").find(kind[0]) == std::string::npos)
    throw ArgumentTypeError(std::string(name) + ": expected " + expected + ", got " +
                            describeValue(x, a));
  if (nb::cast<int>(a.attr("ndim")) != ndim) throw fail(describeValue(x, a));
  nb::object c = numpy.attr("ascontiguousarray")(a, "dtype"_a = "float64");
  if (!nb::try_cast(c, array, false))  // cannot happen: c is a native float64 C array
    throw fail(describeValue(x, a));
  return array;
}

/// "real numbers of shape (3,)" unless the caller says what it expects.
inline std::string expectedText(const char* what, Eigen::Index n0, Eigen::Index n1, int ndim) {
  if (what) return what;
  return "real numbers of shape " + shapeText(n0, n1, ndim);
}

}  // namespace detail

/// A float64 vector read from an array argument; keeps the array it reads alive. Binds to
/// `Eigen::Ref<const Eigen::VectorXd>` without a copy.
class VectorArg : public Eigen::Map<const Eigen::VectorXd> {
 public:
  explicit VectorArg(F64Array a)
      : Eigen::Map<const Eigen::VectorXd>(a.data(), static_cast<Eigen::Index>(a.shape(0))),
        array_(std::move(a)) {}

 private:
  F64Array array_;
};

/// `x` as a float64 vector. `size` (-1: any) or `what` (e.g. "a 3-vector of shape (3,)") only
/// serve the message of a wrong dtype or number of dimensions: the size is the core's check.
inline VectorArg vectorArg(ArrayLike x, const char* name, Eigen::Index size = -1,
                           const char* what = nullptr) {
  return VectorArg(
      detail::floatValues(x.object, name, 1, detail::expectedText(what, size, 0, 1)));
}

/// `x` as a float64 matrix (a copy; the bindings' matrices are small).
inline Eigen::MatrixXd matrixArg(ArrayLike x, const char* name, Eigen::Index rows = -1,
                                 Eigen::Index cols = -1, const char* what = nullptr) {
  const F64Array a =
      detail::floatValues(x.object, name, 2, detail::expectedText(what, rows, cols, 2));
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  return Eigen::Map<const RowMajor>(a.data(), static_cast<Eigen::Index>(a.shape(0)),
                                    static_cast<Eigen::Index>(a.shape(1)));
}

/// An optional vector argument (None: empty).
inline Eigen::VectorXd optionalVectorArg(const std::optional<ArrayLike>& x, const char* name,
                                         Eigen::Index size = -1) {
  if (!x) return Eigen::VectorXd();
  return vectorArg(*x, name, size);
}

/// A number argument given as a Python or numpy scalar (or a 0-d array): a real finite-or-not
/// double; None, strings and complex numbers are rejected naming `name`.
inline bool scalarArg(ArrayLike x, double& out) {
  namespace nb = nanobind;
  PyObject* o = x.object.ptr();
  if (PyBool_Check(o)) return false;  // True is not a gain of 1
  if (PyFloat_Check(o)) {  // float and its subclasses
    out = PyFloat_AsDouble(o);
    return true;
  }
  if (PyLong_Check(o)) {  // int and its subclasses (IntEnum); beyond a double: +-inf
    out = PyLong_AsDouble(o);
    if (out == -1.0 && PyErr_Occurred()) {
      PyErr_Clear();
      out = PyObject_RichCompareBool(o, nb::int_(0).ptr(), Py_LT) == 1 ? -HUGE_VAL : HUGE_VAL;
    }
    return true;
  }
  if (x.object.is_none()) return false;
  if (nb::hasattr(x.object, "dtype")) {  // numpy scalars and 0-d arrays of real numbers
    static nb::handle numpy = nb::module_::import_("numpy").release();
    nb::object a = numpy.attr("asarray")(x.object);
    const std::string kind = nb::cast<std::string>(a.attr("dtype").attr("kind"));
    if (nb::cast<int>(a.attr("ndim")) != 0 || kind.size() != 1 ||
        std::string("iuf").find(kind[0]) == std::string::npos)
      return false;  // not bool ("b"), complex, strings, objects
    out = nb::cast<double>(a.attr("item")());
    return true;
  }
  // Other real numbers (fractions.Fraction, decimal.Decimal): __float__, not str or complex.
  if (PyUnicode_Check(o) || PyBytes_Check(o) || PyComplex_Check(o) ||
      !PyObject_HasAttrString(o, "__float__"))
    return false;
  const double value = PyFloat_AsDouble(o);
  if (value == -1.0 && PyErr_Occurred()) {
    PyErr_Clear();
    return false;
  }
  out = value;
  return true;
}


/// A short description of what the caller passed: "'abc' (str)", "None", "[1.0] (list)".
inline std::string describeObject(nanobind::handle x) {
  namespace nb = nanobind;
  if (x.is_none()) return "None";
  std::string text = nb::repr(x).c_str();
  if (text.size() > 60) text = text.substr(0, 57) + "...";
  return text + " (" + std::string(nb::type_name(x.type()).c_str()) + ")";
}

/// A real number argument (Python or numpy scalar, 0-d array); anything else is rejected with
/// "NAME: expected a real number, got ...". The range is the core's check.
inline double numberArg(ArrayLike x, const char* name) {
  double out = 0.0;
  if (PyBool_Check(x.object.ptr()) || !scalarArg(x, out))
    throw ArgumentTypeError(std::string(name) + ": expected a real number, got " +
                          describeObject(x.object));
  return out;
}

/// An optional array given explicitly must not be empty: None (not an empty array) asks for the
/// default, so an empty array is a mistake, not a request.
inline void checkGiven(Eigen::Index size, const char* name, const std::string& expected) {
  if (size == 0)
    throw InvalidArgument(std::string(name) + ": expected " + expected +
                          ", got an empty array (pass None for the default)");
}

/// A gain given as a number (Python or numpy scalar: times identity) or a k x k matrix.
inline Eigen::MatrixXd gainMatrix(ArrayLike value, int k, const char* name) {
  namespace nb = nanobind;
  double number = 0.0;
  const std::string expected = std::string(name) + ": expected a number or a " +
                               std::to_string(k) + "x" + std::to_string(k) + " matrix";
  if (scalarArg(value, number)) return number * Eigen::MatrixXd::Identity(k, k);
  if (value.object.is_none() || nb::isinstance<nb::str>(value.object))
    throw ArgumentTypeError(expected + ", got " + describeObject(value.object));
  // The matrix's own message, with this argument's expectation.
  auto reword = [&](const InvalidArgument& e) {
    const std::string what = e.what();
    const auto got = what.find(", got ");
    return expected + (got == std::string::npos ? ": " + what : what.substr(got));
  };
  try {
    Eigen::MatrixXd K = matrixArg(value, name, k, k);
    checkGiven(K.size(), name, "a number or a " + std::to_string(k) + "x" + std::to_string(k) +
                                   " matrix");
    return K;
  } catch (const ArgumentTypeError& e) {
    throw ArgumentTypeError(reword(e));
  } catch (const InvalidArgument& e) {
    throw InvalidArgument(reword(e));
  }
}

/// Torque limits given as a number (|tau_i| <= x), a vector of shape (n,) (|tau_i| <= x_i) or an
/// array of shape (2, n) (lower; upper); inf: no bound. Errors name torque_limits.
inline void torqueLimitsArg(ArrayLike x_in, int n, Eigen::VectorXd& tau_min,
                            Eigen::VectorXd& tau_max) {
  namespace nb = nanobind;
  double x = 0;
  if (scalarArg(x_in, x)) {
    tau_max = Eigen::VectorXd::Constant(n, x);
    tau_min = -tau_max;
  } else {
    const nb::object a = nb::module_::import_("numpy").attr("asarray")(x_in.object);
    if (nb::cast<int>(a.attr("ndim")) == 2) {
      const Eigen::MatrixXd L = matrixArg(x_in, "torque_limits", 2, n);
      if (L.rows() != 2 || L.cols() != n)
        throw InvalidArgument("torque_limits: expected a number, a vector of shape (" +
                              std::to_string(n) + ",) or an array of shape (2, " +
                              std::to_string(n) + ") (lower; upper), got shape (" +
                              std::to_string(L.rows()) + ", " +
                              std::to_string(L.cols()) + ")");
      tau_min = L.row(0).transpose();
      tau_max = L.row(1).transpose();
    } else {
      tau_max = vectorArg(x_in, "torque_limits", n);
      tau_min = -tau_max;
    }
  }
  for (const Eigen::VectorXd* x : {&tau_max, &tau_min}) {
    if (x->size() != n)
      throw InvalidArgument("torque_limits: expected a number, a vector of shape (" +
                            std::to_string(n) + ",) or an array of shape (2, " +
                            std::to_string(n) + ") (lower; upper), got " +
                            std::to_string(x->size()) + " bounds");
    for (Eigen::Index i = 0; i < n; ++i) {
      const double xi = (*x)[i];
      if (std::isnan(xi))
        throw InvalidArgument("torque_limits: expected numbers (inf: no bound), got "
                              "NaN at index " + std::to_string(i));
      if (std::isfinite(xi) && std::abs(xi) > bimanual::kInputBound)
        throw InvalidArgument("torque_limits: expected |x| <= " +
                              bimanual::detail::fmt(bimanual::kInputBound) + " or inf (no bound), got " +
                              bimanual::detail::fmt(xi) + " at index " + std::to_string(i));
    }
  }
  for (Eigen::Index i = 0; i < n; ++i)
    if (tau_max[i] < tau_min[i])
      throw InvalidArgument(
          "torque_limits: expected bounds >= 0 (|tau_i| <= bound_i) or lower <= "
          "upper, got " + bimanual::detail::fmt(tau_min[i]) + " > " +
          bimanual::detail::fmt(tau_max[i]) + " at index " + std::to_string(i));
}

/// An integer argument in [lo, hi] (Python or numpy integer); floats, strings and integers out
/// of range are rejected naming `name`.
inline int intArg(ArrayLike x, const char* name, long long lo, long long hi,
                  const char* meaning = "") {
  namespace nb = nanobind;
  PyObject* o = x.object.ptr();
  const bool integer = !PyBool_Check(o) && (PyLong_Check(o) || PyIndex_Check(o)) &&
                       !PyFloat_Check(o);
  std::string range = "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  if (*meaning) range += std::string(" (") + meaning + ")";
  if (!integer)
    throw ArgumentTypeError(std::string(name) + ": expected " + range + ", got " +
                          describeObject(x.object));
  nb::object index = nb::steal(PyNumber_Index(o));
  if (!index.is_valid()) {
    if (!PyErr_ExceptionMatches(PyExc_TypeError)) throw nb::python_error();  // e.g. MemoryError
    PyErr_Clear();
    throw ArgumentTypeError(std::string(name) + ": expected " + range + ", got " +
                            describeObject(x.object));
  }
  int overflow = 0;
  const long long value = PyLong_AsLongLongAndOverflow(index.ptr(), &overflow);
  if (overflow != 0 || value < lo || value > hi)
    throw InvalidArgument(std::string(name) + ": expected " + range + ", got " +
                          std::string(nb::str(index).c_str()));
  return static_cast<int>(value);
}

/// A str argument; bytes and everything else are rejected naming `name`. A NUL character is
/// rejected too (the C++ side would cut the string there).
inline std::string stringArg(nanobind::handle x, const char* name) {
  namespace nb = nanobind;
  if (!nb::isinstance<nb::str>(x))
    throw ArgumentTypeError(std::string(name) + ": expected a str, got " + describeObject(x));
  Py_ssize_t size = 0;
  const char* utf8 = PyUnicode_AsUTF8AndSize(x.ptr(), &size);
  if (!utf8) {  // e.g. a lone surrogate: not text that UTF-8 can carry
    PyErr_Clear();
    throw InvalidArgument(std::string(name) + ": expected text encodable as UTF-8, got " +
                          describeObject(x));
  }
  std::string s(utf8, static_cast<std::size_t>(size));
  if (s.find('\0') != std::string::npos)
    throw InvalidArgument(std::string(name) + ": expected a str without NUL characters, got one "
                          "at position " + std::to_string(s.find('\0')));
  return s;
}

/// A list (or tuple) of str, e.g. joint names.
inline std::vector<std::string> stringListArg(nanobind::handle x, const char* name) {
  namespace nb = nanobind;
  if (nb::isinstance<nb::str>(x) || !(nb::isinstance<nb::list>(x) || nb::isinstance<nb::tuple>(x)))
    throw ArgumentTypeError(std::string(name) + ": expected a list of str, got " +
                          describeObject(x));
  std::vector<std::string> out;
  for (nb::handle item : x) {
    if (!nb::isinstance<nb::str>(item))
      throw ArgumentTypeError(std::string(name) + ": expected a list of str, got an item " +
                            describeObject(item));
    out.push_back(stringArg(item, name));
  }
  return out;
}

/// An argument that must be a member of the bound enum E (`what` lists them), by value.
template <typename E>
E enumArg(nanobind::handle x, const char* name, const char* what) {
  namespace nb = nanobind;
  if (!nb::isinstance<E>(x))
    throw ArgumentTypeError(std::string(name) + ": expected " + what + ", got " +
                          describeObject(x));
  return nb::cast<E>(x);
}

/// An argument that must be an instance of the bound class T (`what`, e.g. "a
/// bimanual.SystemModel"): a reference to it, or InvalidArgument naming `name`.
template <typename T>
T& objectArg(nanobind::handle x, const char* name, const char* what) {
  namespace nb = nanobind;
  if (!nb::isinstance<T>(x))
    throw ArgumentTypeError(std::string(name) + ": expected " + what + ", got " +
                            describeObject(x));
  if (!nb::inst_ready(x))  // e.g. SystemModel.__new__(SystemModel): never constructed
    throw ArgumentTypeError(std::string(name) + ": expected " + what +
                            ", got an instance that was not initialised");
  return nb::cast<T&>(x);
}

}  // namespace bimanual::python
