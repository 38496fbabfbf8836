// A non-owning reference to a callable, for callbacks that are only called during the call
// they are passed to. Unlike std::function it never allocates (a captured lambda of any size
// is referenced, not copied), so hot paths can take callbacks.
#pragma once

#include <type_traits>
#include <utility>

namespace tp {

template <typename Signature>
class FunctionRef;

template <typename R, typename... Args>
class FunctionRef<R(Args...)> {
 public:
  FunctionRef() = default;

  // A plain function.
  FunctionRef(R (*fn)(Args...))  // NOLINT(google-explicit-constructor)
      : call_(fn ? &call_function : nullptr) {
    target_.function = fn;
  }

  // A callable object (lambda, functor); it must outlive every call through this reference.
  template <typename F, typename = std::enable_if_t<!std::is_same_v<std::decay_t<F>, FunctionRef> &&
                                                   !std::is_pointer_v<std::decay_t<F>> &&
                                                   std::is_invocable_r_v<R, F&, Args...>>>
  FunctionRef(F&& f)  // NOLINT(google-explicit-constructor): used like std::function
      : call_(&call_object<std::remove_reference_t<F>>) {
    target_.object = const_cast<void*>(static_cast<const void*>(std::addressof(f)));
  }

  explicit operator bool() const { return call_ != nullptr; }
  R operator()(Args... args) const { return call_(target_, std::forward<Args>(args)...); }

 private:
  union Target {
    void* object;
    R (*function)(Args...);
  };
  template <typename F>
  static R call_object(Target t, Args... args) {
    return (*static_cast<F*>(t.object))(std::forward<Args>(args)...);
  }
  static R call_function(Target t, Args... args) { return t.function(std::forward<Args>(args)...); }

  Target target_{nullptr};
  R (*call_)(Target, Args...) = nullptr;
};

}  // namespace tp
