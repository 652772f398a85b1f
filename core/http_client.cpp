#include "core/http_client.h"

#include <curl/curl.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <thread>
#include <unordered_map>
#include <unordered_set>

#include "core/disk_cache.h"

namespace softcam {

namespace {

using Clock = std::chrono::steady_clock;

void GlobalInit() {
    static std::once_flag once;
    std::call_once(once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
}

struct EasyDeleter {
    void operator()(CURL* c) const { curl_easy_cleanup(c); }
};

// The calling thread's handle: its connection cache keeps connections alive between requests.
CURL* ThreadHandle() {
    thread_local std::unique_ptr<CURL, EasyDeleter> handle;
    if (!handle) {
        GlobalInit();
        handle.reset(curl_easy_init());
        if (!handle) throw IoError("HTTP: cannot create a libcurl handle");
    }
    curl_easy_reset(handle.get());
    return handle.get();
}

// Where a response's body goes, bounded by maxBytes.
struct Sink {
    std::string body;
    uint64_t maxBytes = 0;
    bool overflow = false;
    char error[CURL_ERROR_SIZE] = {};
};

size_t Write(char* data, size_t size, size_t count, void* user) {
    Sink& sink = *static_cast<Sink*>(user);
    const size_t n = size * count;
    if (sink.body.size() + n > sink.maxBytes) {
        sink.overflow = true;
        return 0;  // aborts the transfer: CURLE_WRITE_ERROR
    }
    sink.body.append(data, n);
    return n;
}

// The options every request gets, HttpGet's and the fetcher's alike.
void Configure(CURL* curl, const std::string& url, const HttpOptions& options, Sink* sink) {
    curl_easy_setopt(curl, CURLOPT_URL, url.c_str());
    curl_easy_setopt(curl, CURLOPT_PROTOCOLS_STR, "http,https");
    curl_easy_setopt(curl, CURLOPT_REDIR_PROTOCOLS_STR, "http,https");
    curl_easy_setopt(curl, CURLOPT_FOLLOWLOCATION, 1L);
    curl_easy_setopt(curl, CURLOPT_MAXREDIRS, 5L);
    curl_easy_setopt(curl, CURLOPT_NOSIGNAL, 1L);
    curl_easy_setopt(curl, CURLOPT_CONNECTTIMEOUT_MS, long(options.connectTimeoutSeconds * 1000));
    curl_easy_setopt(curl, CURLOPT_TIMEOUT_MS, long(options.totalTimeoutSeconds * 1000));
    curl_easy_setopt(curl, CURLOPT_LOW_SPEED_LIMIT, options.lowSpeedBytes);
    curl_easy_setopt(curl, CURLOPT_LOW_SPEED_TIME, options.lowSpeedSeconds);
    curl_easy_setopt(curl, CURLOPT_MAXFILESIZE_LARGE, curl_off_t(sink->maxBytes));
    curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, Write);
    curl_easy_setopt(curl, CURLOPT_WRITEDATA, sink);
    curl_easy_setopt(curl, CURLOPT_ERRORBUFFER, sink->error);
    curl_easy_setopt(curl, CURLOPT_USERAGENT, "softcam");
}

// What a finished attempt means.
struct Outcome {
    enum Kind { kBody, kNotFound, kTooLarge, kRetryable, kFailed } kind = kBody;
    std::string cause;
};

Outcome Classify(CURLcode rc, long status, const Sink& sink) {
    // A 404 says so even when its page is larger than the bound.
    if (status == 404 || status == 410) return {Outcome::kNotFound, "not found (HTTP " + std::to_string(status) + ")"};
    if (sink.overflow || rc == CURLE_FILESIZE_EXCEEDED) return {Outcome::kTooLarge, ""};
    if (rc != CURLE_OK) {
        std::string cause = sink.error[0] ? sink.error : curl_easy_strerror(rc);
        switch (rc) {
            // The handshake or the certificate: a configuration that will not change by itself
            // (a server that is merely down refuses the connection instead).
            case CURLE_SSL_CONNECT_ERROR: case CURLE_PEER_FAILED_VERIFICATION: case CURLE_SSL_CERTPROBLEM:
            case CURLE_SSL_CACERT_BADFILE: case CURLE_SSL_CIPHER: case CURLE_SSL_ISSUER_ERROR:
            case CURLE_SSL_PINNEDPUBKEYNOTMATCH: case CURLE_SSL_CRL_BADFILE: case CURLE_SSL_CLIENTCERT:
            case CURLE_SSL_INVALIDCERTSTATUS: case CURLE_SSL_ENGINE_NOTFOUND: case CURLE_SSL_ENGINE_SETFAILED:
            case CURLE_USE_SSL_FAILED:
                return {Outcome::kFailed, "TLS: " + cause};
            // The URL, a protocol or a redirect loop: will not pass either.
            case CURLE_URL_MALFORMAT: case CURLE_NOT_BUILT_IN: case CURLE_UNSUPPORTED_PROTOCOL:
            case CURLE_TOO_MANY_REDIRECTS:
                return {Outcome::kFailed, cause};
            // Refused, reset, timed out, too slow, DNS: may pass.
            default:
                return {Outcome::kRetryable, cause};
        }
    }
    // A server that is overloaded or rate-limits (408 request timeout, 429 too many requests).
    if (status >= 500 || status == 408 || status == 429) {
        return {Outcome::kRetryable, (status >= 500 ? "server error (HTTP " : "server busy (HTTP ") + std::to_string(status) + ")"};
    }
    if (status < 200 || status >= 300) return {Outcome::kFailed, "HTTP " + std::to_string(status)};
    return {Outcome::kBody, ""};
}

// The exception a final outcome (not kBody, not a retry to come) throws.
std::exception_ptr ErrorFor(const Outcome& o, const std::string& url, uint64_t maxBytes, int attempts) {
    const std::string after = attempts > 1 ? " (after " + std::to_string(attempts) + " attempts)" : "";
    switch (o.kind) {
        case Outcome::kTooLarge:
            return std::make_exception_ptr(
                FormatError(url + ": response larger than " + std::to_string(maxBytes) + " bytes, rejected"));
        case Outcome::kNotFound:
            return std::make_exception_ptr(HttpNotFound(url + ": " + o.cause));
        case Outcome::kRetryable:
            return std::make_exception_ptr(TransientIoError(url + ": " + o.cause + after));
        default:
            return std::make_exception_ptr(IoError(url + ": " + o.cause + after));
    }
}

}  // namespace

bool IsHttpUrl(const std::string& text) {
    std::string head = text.substr(0, 8);
    std::transform(head.begin(), head.end(), head.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return head.rfind("http://", 0) == 0 || head.rfind("https://", 0) == 0;
}

std::string HttpGet(const std::string& url, uint64_t maxBytes, const HttpOptions& options) {
    if (!IsHttpUrl(url)) throw UsageError(url + ": not an http or https URL");
    double backoff = options.backoffSeconds;
    for (int attempt = 1;; ++attempt) {
        CURL* curl = ThreadHandle();
        Sink sink;
        sink.maxBytes = maxBytes;
        Configure(curl, url, options, &sink);
        const CURLcode rc = curl_easy_perform(curl);
        long status = 0;
        curl_easy_getinfo(curl, CURLINFO_RESPONSE_CODE, &status);
        const Outcome outcome = Classify(rc, status, sink);
        // The handle outlives `sink`: it must not point into it (the reset keeps the connection).
        curl_easy_reset(curl);
        if (outcome.kind == Outcome::kBody) return std::move(sink.body);
        if (outcome.kind != Outcome::kRetryable || attempt > options.retries) {
            std::rethrow_exception(ErrorFor(outcome, url, maxBytes, attempt));
        }
        std::this_thread::sleep_for(std::chrono::duration<double>(backoff));
        backoff *= 2;
    }
}

// ------------------------------------------------------------------------------------------
// HttpFetcher

struct HttpFetcher::State {
    // One wanted URL, from the first Prefetch or Get that names it until its body is read or
    // nobody wants it.
    struct Transfer {
        Request request;
        size_t priority = 0;  // index in the latest Prefetch list
        bool wanted = false;  // in the latest Prefetch list
        int waiters = 0;      // Get calls waiting for it
        // Owned by the worker thread while running (easy != nullptr): the sink fills unlocked.
        CURL* easy = nullptr;
        Sink sink;
        int attempt = 0;
        double backoff = 0;
        Clock::time_point notBefore{};
        bool done = false;
        std::string body;
        std::exception_ptr error;
    };

    Options options;
    CURLM* multi = nullptr;
    mutable std::mutex mutex;
    std::condition_variable finished;  // a transfer is done (or the fetcher stops)
    std::unordered_map<std::string, std::unique_ptr<Transfer>> transfers;
    int running = 0;
    size_t unread = 0;  // done, with a body nobody has read yet
    // Bodies handed to a Get whose URL the latest list still names: the caller is decoding them,
    // so fetching them again would be waste. Trimmed to the list on every Prefetch.
    std::unordered_set<std::string> delivered;
    // Bodies for the disk cache, written by the worker with the lock released.
    std::vector<std::pair<std::string, std::string>> toStore;
    bool stopping = false;
    Stats stats;
    std::thread worker;

    bool Unwanted(const Transfer& t) const { return !t.wanted && t.waiters == 0; }

    void Wake() { curl_multi_wakeup(multi); }

    // With the lock held, on the worker: ends a running transfer's attempt (finished, cancelled
    // or preempted) and frees its connection slot.
    void Detach(Transfer& t) {
        curl_multi_remove_handle(multi, t.easy);
        curl_easy_cleanup(t.easy);
        t.easy = nullptr;
        --running;
    }

    // With the lock held: drops a transfer that is not running.
    void Erase(const std::string& url) {
        auto it = transfers.find(url);
        if (it->second->done && !it->second->error) --unread;
        transfers.erase(it);
    }

    // With the lock held: cancels unwanted running transfers and starts wanted ones, Get's first,
    // then in priority order, within the connection bound and the bound on unread bodies.
    void Schedule() {
        for (auto it = transfers.begin(); it != transfers.end();) {
            Transfer& t = *it->second;
            if (t.easy && Unwanted(t)) {
                Detach(t);
                ++stats.cancelled;
                it = transfers.erase(it);
            } else {
                ++it;
            }
        }
        const int maxConnections = options.maxConnections;
        std::vector<Transfer*> ready;
        const Clock::time_point now = Clock::now();
        size_t readyWaited = 0;
        for (auto& [url, t] : transfers) {
            if (!t->easy && !t->done && t->notBefore <= now && !Unwanted(*t)) {
                ready.push_back(t.get());
                readyWaited += t->waiters > 0;
            }
        }
        // A Get must not wait behind prefetches: with every connection busy, the least wanted
        // prefetch nobody waits for goes back to the list (it starts again later, its attempt
        // not counted).
        while (readyWaited > 0 && running >= maxConnections) {
            Transfer* victim = nullptr;
            for (auto& [url, t] : transfers) {
                if (t->easy && t->waiters == 0 && (!victim || t->priority > victim->priority)) victim = t.get();
            }
            if (!victim) break;
            Detach(*victim);
            --victim->attempt;
            --readyWaited;  // one connection freed for one waiter
            ++stats.preempted;
        }
        if (running >= maxConnections) return;
        std::sort(ready.begin(), ready.end(), [](const Transfer* a, const Transfer* b) {
            if ((a->waiters > 0) != (b->waiters > 0)) return a->waiters > 0;
            return a->priority < b->priority;
        });
        for (Transfer* t : ready) {
            if (running >= maxConnections) break;
            // Prefetches stop while bodies wait unread; a Get always starts.
            if (t->waiters == 0 && running + unread >= size_t(maxConnections)) break;
            Start(*t);
        }
    }

    void Start(Transfer& t) {
        CURL* easy = curl_easy_init();
        if (!easy) {
            Finish(t, std::make_exception_ptr(IoError(t.request.url + ": cannot create a libcurl handle")));
            return;
        }
        t.sink = Sink{};
        t.sink.maxBytes = t.request.maxBytes;
        Configure(easy, t.request.url, options.http, &t.sink);
        curl_easy_setopt(easy, CURLOPT_PRIVATE, &t);
        if (curl_multi_add_handle(multi, easy) != CURLM_OK) {
            curl_easy_cleanup(easy);
            Finish(t, std::make_exception_ptr(IoError(t.request.url + ": cannot start the request")));
            return;
        }
        t.easy = easy;
        ++t.attempt;
        ++running;
        ++stats.started;
        stats.peakActive = std::max(stats.peakActive, running);
    }

    // With the lock held: the transfer's final result.
    void Finish(Transfer& t, std::exception_ptr error) {
        t.done = true;
        t.error = std::move(error);
        if (!t.error) ++unread;
        finished.notify_all();
        if (Unwanted(t)) {  // nobody wants it now: drop it (its body is in the disk cache if any)
            if (!t.error) ++stats.discarded;
            Erase(t.request.url);
        }
    }

    // With the lock held: one attempt of `t` finished with `rc`.
    void Completed(Transfer& t, CURLcode rc) {
        long status = 0;
        curl_easy_getinfo(t.easy, CURLINFO_RESPONSE_CODE, &status);
        Detach(t);
        const Outcome outcome = Classify(rc, status, t.sink);
        if (outcome.kind == Outcome::kBody) {
            ++stats.completed;
            stats.bytes += t.sink.body.size();
            t.body = std::move(t.sink.body);
            if (options.diskCache) toStore.emplace_back(t.request.cacheKey.empty() ? t.request.url : t.request.cacheKey, t.body);
            Finish(t, nullptr);
        } else if (outcome.kind == Outcome::kRetryable && Unwanted(t)) {
            Erase(t.request.url);  // nobody would read the retry's body
        } else if (outcome.kind == Outcome::kRetryable && t.attempt <= options.http.retries) {
            t.backoff = t.backoff == 0 ? options.http.backoffSeconds : 2 * t.backoff;
            t.notBefore = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(t.backoff));
            ++stats.retried;
        } else {
            Finish(t, ErrorFor(outcome, t.request.url, t.request.maxBytes, t.attempt));
        }
    }

    void Run() {
        std::unique_lock<std::mutex> lock(mutex);
        while (!stopping) {
            Schedule();
            lock.unlock();
            int stillRunning = 0;
            curl_multi_perform(multi, &stillRunning);
            lock.lock();
            int left = 0;
            while (CURLMsg* message = curl_multi_info_read(multi, &left)) {
                if (message->msg != CURLMSG_DONE) continue;
                Transfer* t = nullptr;
                curl_easy_getinfo(message->easy_handle, CURLINFO_PRIVATE, &t);
                Completed(*t, message->data.result);
            }
            if (!toStore.empty()) {
                // Waiters already have their bodies; the disk is written without blocking them.
                std::vector<std::pair<std::string, std::string>> store;
                store.swap(toStore);
                lock.unlock();
                for (const auto& [key, body] : store) options.diskCache->Put(key, body);
                lock.lock();
            }
            Schedule();
            // Sleep until a socket is ready, a Prefetch or Get wakes us, or the next retry is due.
            int timeoutMs = 100;
            const Clock::time_point now = Clock::now();
            for (const auto& [url, t] : transfers) {
                if (!t->easy && !t->done && t->notBefore > now) {
                    const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(t->notBefore - now).count();
                    timeoutMs = std::min<int>(timeoutMs, int(ms) + 1);
                }
            }
            lock.unlock();
            curl_multi_poll(multi, nullptr, 0, timeoutMs, nullptr);
            lock.lock();
        }
        // Stopping: every running transfer is cancelled, every waiter told.
        for (auto& [url, t] : transfers) {
            if (t->easy) Detach(*t);
            if (!t->done) {
                t->done = true;
                t->error = std::make_exception_ptr(IoError(url + ": cancelled (the pyramid was closed)"));
            }
        }
        finished.notify_all();
    }
};

HttpFetcher::HttpFetcher(Options options) : state_(std::make_unique<State>()) {
    GlobalInit();
    State& s = *state_;
    s.options = std::move(options);
    s.options.maxConnections = std::clamp(s.options.maxConnections, 1, 64);
    s.multi = curl_multi_init();
    if (!s.multi) throw IoError("HTTP: cannot create a libcurl multi handle");
    // Keep-alive within a bound: at most maxConnections open, all to the one server.
    curl_multi_setopt(s.multi, CURLMOPT_MAX_TOTAL_CONNECTIONS, long(s.options.maxConnections));
    curl_multi_setopt(s.multi, CURLMOPT_MAX_HOST_CONNECTIONS, long(s.options.maxConnections));
    curl_multi_setopt(s.multi, CURLMOPT_MAXCONNECTS, long(s.options.maxConnections));
    s.worker = std::thread([&s] { s.Run(); });
}

void HttpFetcher::Shutdown() {
    State& s = *state_;
    std::lock_guard<std::mutex> lock(s.mutex);
    s.stopping = true;
    s.Wake();
}

HttpFetcher::~HttpFetcher() {
    State& s = *state_;
    Shutdown();
    s.worker.join();  // it cancels every transfer and marks it done
    // Get calls still waiting hold references into `transfers`: let them leave first.
    std::unique_lock<std::mutex> lock(s.mutex);
    s.finished.wait(lock, [&] {
        for (const auto& [url, t] : s.transfers) {
            if (t->waiters > 0) return false;
        }
        return true;
    });
    s.transfers.clear();
    lock.unlock();
    curl_multi_cleanup(s.multi);
}

void HttpFetcher::Prefetch(const std::vector<Request>& wanted) {
    State& s = *state_;
    std::lock_guard<std::mutex> lock(s.mutex);
    if (s.stopping) return;
    for (auto& [url, t] : s.transfers) t->wanted = false;
    std::unordered_set<std::string> delivered;
    for (size_t i = 0; i < wanted.size(); ++i) {
        const Request& r = wanted[i];
        if (s.delivered.count(r.url)) {
            delivered.insert(r.url);
            continue;
        }
        auto it = s.transfers.find(r.url);
        if (it == s.transfers.end()) {
            if (s.options.diskCache && s.options.diskCache->Contains(r.cacheKey.empty() ? r.url : r.cacheKey)) continue;
            auto t = std::make_unique<State::Transfer>();
            t->request = r;
            it = s.transfers.emplace(r.url, std::move(t)).first;
        }
        it->second->wanted = true;
        it->second->priority = i;
    }
    // Finished or waiting transfers nobody wants any more go now; running ones in Schedule.
    for (auto it = s.transfers.begin(); it != s.transfers.end();) {
        State::Transfer& t = *it->second;
        if (!t.easy && s.Unwanted(t)) {
            if (t.done && !t.error) {
                ++s.stats.discarded;
                --s.unread;
            }
            it = s.transfers.erase(it);
        } else {
            ++it;
        }
    }
    s.delivered.swap(delivered);
    s.Wake();
}

std::string HttpFetcher::Get(const Request& request) {
    if (!IsHttpUrl(request.url)) throw UsageError(request.url + ": not an http or https URL");
    State& s = *state_;
    const std::string& cacheKey = request.cacheKey.empty() ? request.url : request.cacheKey;
    std::unique_lock<std::mutex> lock(s.mutex);
    if (s.stopping) throw IoError(request.url + ": cancelled (the pyramid was closed)");
    auto it = s.transfers.find(request.url);
    // A body fetched or on its way is taken from memory; otherwise the disk cache comes first.
    const bool underway = it != s.transfers.end() && (it->second->easy || it->second->done);
    if (!underway && s.options.diskCache) {
        lock.unlock();
        std::optional<std::string> body = s.options.diskCache->Get(cacheKey);
        lock.lock();
        if (body) {
            ++s.stats.diskHits;
            s.delivered.insert(request.url);
            return std::move(*body);
        }
        if (s.stopping) throw IoError(request.url + ": cancelled (the pyramid was closed)");
        it = s.transfers.find(request.url);
    }
    if (it == s.transfers.end()) {
        auto t = std::make_unique<State::Transfer>();
        t->request = request;
        it = s.transfers.emplace(request.url, std::move(t)).first;
    }
    State::Transfer& t = *it->second;
    ++t.waiters;
    s.Wake();
    s.finished.wait(lock, [&] { return t.done; });
    --t.waiters;
    std::exception_ptr error = t.error;
    std::string body = t.waiters == 0 ? std::move(t.body) : t.body;
    if (t.waiters == 0 && !s.stopping) {
        if (!error) s.delivered.insert(request.url);
        s.Erase(request.url);
        s.Wake();  // an unread slot is free: the next prefetch may start
    }
    if (s.stopping) s.finished.notify_all();
    lock.unlock();
    if (error) std::rethrow_exception(error);
    return body;
}

HttpFetcher::Stats HttpFetcher::GetStats() const {
    std::lock_guard<std::mutex> lock(state_->mutex);
    Stats stats = state_->stats;
    stats.active = state_->running;
    return stats;
}

}  // namespace softcam
