// HTTP(S) GET for tile pyramids on static web servers (issue 8; docs/pyramids.md "Over HTTP"),
// through libcurl. One easy handle per calling thread, reused across requests, so each loader
// thread keeps its connection alive (the number of connections is the number of threads that
// fetch: the tile cache's bounded loader arena, D23).
//
// Every response is bounded: a body larger than `maxBytes` is cut off as it arrives and the
// request fails. Redirects stay within http and https (at most 5). Timeouts, retries with
// exponential backoff for refused connections, timeouts and 5xx; no retry for 4xx. Errors name
// the URL and the cause ("HTTP 404", "connection refused", "TLS: ...").
#pragma once

#include <cstdint>
#include <string>

#include "core/error.h"

namespace softcam {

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

}  // namespace softcam
