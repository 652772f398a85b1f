// HTTP(S) GET for tile pyramids on static web servers (issue 8; docs/pyramids.md "Over HTTP"),
// through libcurl.
//
//  - HttpGet: one blocking request (the manifest, the sidecar), on the calling thread's own
//    easy handle, which keeps its connection alive between calls.
//  - HttpFetcher: the tiles. One libcurl multi handle on a thread of its own runs up to
//    `maxConnections` transfers at once over kept-alive connections, in the priority order the
//    tile cache gives (Prefetch: the cache's queue, most wanted first), and cancels transfers of
//    tiles the view no longer wants. Get() returns a prefetched body or fetches it at once.
//
// Every response is bounded: a body larger than `maxBytes` is cut off as it arrives and the
// request fails. Redirects stay within http and https (at most 5). Timeouts, a low-speed cutoff
// (a slow drip), retries with exponential backoff for refused connections, timeouts and 5xx; no
// retry for 4xx or TLS failures. Errors name the URL and the cause ("HTTP 404", "connection
// refused", "TLS: ...").
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/error.h"

namespace softcam {

class DiskCache;

/// A URL whose server answered 404 or 410: the resource is not there (a missing tile falls back
/// to coarser data; a missing sidecar is optional).
class HttpNotFound : public IoError {
public:
    using IoError::IoError;
};

struct HttpOptions {
    double connectTimeoutSeconds = 5;
    double totalTimeoutSeconds = 30;
    /// A transfer slower than lowSpeedBytes per second for lowSpeedSeconds fails (a slow drip).
    long lowSpeedBytes = 256;
    long lowSpeedSeconds = 10;
    int retries = 2;               ///< further attempts after a retryable failure
    double backoffSeconds = 0.25;  ///< before the first retry; doubles each time
};

/// GETs `url` (http:// or https://) and returns the body. Throws HttpNotFound (404, 410),
/// FormatError (a body over maxBytes: "response larger than N bytes"), TransientIoError when the
/// retries of a refused or timed-out connection or a 5xx ran out, IoError otherwise (TLS, 4xx).
std::string HttpGet(const std::string& url, uint64_t maxBytes, const HttpOptions& options = {});

/// True for "http://" and "https://" (any case).
bool IsHttpUrl(const std::string& text);

/// Parallel GETs over a bounded number of kept-alive connections, in priority order, with
/// cancellation (see the file comment). Thread-safe.
class HttpFetcher {
public:
    struct Options {
        /// Transfers at once, and connections kept alive (1 to 64).
        int maxConnections = 6;
        HttpOptions http;
        /// Optional: bodies are looked up here before any request and stored here after one.
        std::shared_ptr<DiskCache> diskCache;
    };
    struct Request {
        std::string url;
        uint64_t maxBytes = 0;
        /// The disk cache's key (empty: the URL).
        std::string cacheKey;
    };
    struct Stats {
        uint64_t started = 0;    ///< transfers started (retries included)
        uint64_t completed = 0;  ///< bodies received whole
        uint64_t cancelled = 0;  ///< transfers stopped because nothing wanted them any more
        uint64_t preempted = 0;  ///< prefetches stopped (and queued again) to make room for a Get
        uint64_t discarded = 0;  ///< prefetched bodies dropped unread (no longer wanted)
        uint64_t retried = 0;    ///< attempts repeated after a retryable failure
        uint64_t diskHits = 0;   ///< bodies the disk cache gave (no request)
        uint64_t bytes = 0;      ///< body bytes received
        int active = 0;          ///< transfers running now
        int peakActive = 0;
    };

    explicit HttpFetcher(Options options);
    /// Shutdown(), then waits for the Get calls still returning. No call may start after it.
    ~HttpFetcher();
    HttpFetcher(const HttpFetcher&) = delete;
    HttpFetcher& operator=(const HttpFetcher&) = delete;

    /// Replaces the list of wanted bodies (first = most wanted). Transfers start in that order as
    /// connections free up; a running transfer nobody wants any more (not in the list, no Get
    /// waiting for it) is cancelled, and a finished body nobody wants is dropped. Bodies fetched
    /// ahead and not yet read are bounded by maxConnections, so memory stays bounded.
    void Prefetch(const std::vector<Request>& wanted);
    /// The body: from the disk cache, a finished prefetch, or a transfer that starts now ahead of
    /// every prefetch (with every connection busy, the least wanted prefetch makes room); waits
    /// for it. Throws as HttpGet does.
    std::string Get(const Request& request);

    /// Cancels every transfer: waiting and later Get calls throw IoError ("cancelled"), Prefetch
    /// does nothing. For a pyramid being closed, so that its loaders stop at once.
    void Shutdown();

    Stats GetStats() const;

private:
    struct State;
    std::unique_ptr<State> state_;
};

}  // namespace softcam
