// SIGINT, SIGTERM and SIGHUP handled by one function while a scope lives (a long build removing
// its temporary output), the previous handlers restored afterwards. A signal that was ignored
// (SIGHUP under nohup) stays ignored.
#pragma once

#include <signal.h>

#include <array>

namespace softcam {

class ScopedSignalHandler {
public:
    using Handler = void (*)(int);
    /// Installs `handler` when `enabled`; otherwise does nothing.
    ScopedSignalHandler(Handler handler, bool enabled = true) {
        if (!enabled) return;
        struct sigaction action {};
        action.sa_handler = handler;
        sigemptyset(&action.sa_mask);
        for (size_t i = 0; i < kSignals.size(); ++i) {
            installed_[i] = ::sigaction(kSignals[i], &action, &previous_[i]) == 0;
            if (installed_[i] && previous_[i].sa_handler == SIG_IGN) {
                ::sigaction(kSignals[i], &previous_[i], nullptr);
                installed_[i] = false;
            }
        }
    }
    ~ScopedSignalHandler() {
        for (size_t i = 0; i < kSignals.size(); ++i) {
            if (installed_[i]) ::sigaction(kSignals[i], &previous_[i], nullptr);
        }
    }
    ScopedSignalHandler(const ScopedSignalHandler&) = delete;
    ScopedSignalHandler& operator=(const ScopedSignalHandler&) = delete;

private:
    static constexpr std::array<int, 3> kSignals = {SIGINT, SIGTERM, SIGHUP};
    std::array<bool, 3> installed_{};
    std::array<struct sigaction, 3> previous_{};
};

}  // namespace softcam
