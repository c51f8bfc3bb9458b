// The forked child of the benchmarks: each measurement runs in its own process, so that its
// peak resident memory (ru_maxrss from wait4) is its own.
#pragma once

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <functional>
#include <type_traits>

namespace vqb {

// Runs `child` in a forked process and returns the result it computed there (sent back through
// a pipe, so `R` is trivially copyable), with its `peak_kb` set to the child's peak resident
// set in KiB. A child that fails ends the benchmark (exit status 2).
template <class R>
R run_in_child(const std::function<R()> &child) {
    static_assert(std::is_trivially_copyable<R>::value, "sent through a pipe");
    int fd[2];
    if (pipe(fd) != 0) std::abort();
    pid_t pid = fork();
    if (pid == 0) {
        close(fd[0]);
        R r = child();
        if (write(fd[1], &r, sizeof r) != (ssize_t)sizeof r) std::abort();
        _exit(0);
    }
    close(fd[1]);
    R r{};
    if (read(fd[0], &r, sizeof r) != (ssize_t)sizeof r) {
        std::printf("child failed\n");
        std::exit(2);
    }
    close(fd[0]);
    int status = 0;
    struct rusage ru;
    wait4(pid, &status, 0, &ru);
    r.peak_kb = ru.ru_maxrss;
    return r;
}

}  // namespace vqb
