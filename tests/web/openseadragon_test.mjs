// Drives Debian's headless Chromium with playwright-core (issue 8, "The web"): opens PAGE_URL (an
// OpenSeadragon page served by nginx), waits until OpenSeadragon says the image is fully loaded,
// screenshots the viewer element to SCREENSHOT (PNG) and writes REPORT (JSON): what the page
// requested, every response of 400 or more, failed requests, console errors, page errors,
// OpenSeadragon's tile-load failures, the drawer it used and how long loading took.
// The caller (openseadragon_test.sh) judges the report and compares the screenshot.
//
// Usage: node openseadragon_test.mjs PAGE_URL SCREENSHOT REPORT USER_DATA_DIR [TIMEOUT_MS]
// Exit codes: 0 a screenshot and a report were written (the report may still hold failures),
// 1 the browser could not be driven at all.
//
// playwright-core never downloads a browser: it launches /usr/bin/chromium (CHROMIUM overrides).
import { writeFileSync } from 'node:fs';
import { chromium } from 'playwright-core';

const [pageUrl, screenshotPath, reportPath, userDataDir, timeoutArg] = process.argv.slice(2);
if (!pageUrl || !screenshotPath || !reportPath || !userDataDir) {
    console.error('usage: node openseadragon_test.mjs PAGE_URL SCREENSHOT REPORT USER_DATA_DIR [TIMEOUT_MS]');
    process.exit(2);
}
const timeoutMs = Number(timeoutArg || 20000);
const executablePath = process.env.CHROMIUM || '/usr/bin/chromium';

const report = {
    page: pageUrl,
    executable: executablePath,
    browserVersion: null,
    requests: [],          // every URL the page asked for, in order
    badResponses: [],      // status >= 400: "STATUS URL"
    failedRequests: [],    // network failures: "URL: reason"
    consoleErrors: [],     // console.error and console warnings that OpenSeadragon marks as errors
    pageErrors: [],        // uncaught exceptions
    osd: null,             // what the page says about OpenSeadragon (version, drawer, loaded, ...)
    fullyLoaded: false,
    loadMs: null,
    failures: [],          // reasons this run is not a pass, judged here (the shell adds the image check)
};

const started = Date.now();
let context;
try {
    context = await chromium.launchPersistentContext(userDataDir, {
        executablePath,
        headless: true,
        // No GPU, no network beyond loopback, no background services, a fresh profile.
        args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
               '--disable-background-networking', '--disable-component-update', '--disable-sync'],
        viewport: { width: 1200, height: 700 },
        deviceScaleFactor: 1,
        timeout: 30000,
    });
} catch (e) {
    console.error(`openseadragon_test: cannot launch ${executablePath}: ${e.message}`);
    process.exit(1);
}

try {
    report.browserVersion = context.browser()?.version() ?? null;
    const page = context.pages()[0] ?? await context.newPage();
    page.on('request', (r) => report.requests.push(r.url()));
    page.on('response', (r) => { if (r.status() >= 400) report.badResponses.push(`${r.status()} ${r.url()}`); });
    page.on('requestfailed', (r) => report.failedRequests.push(`${r.url()}: ${r.failure()?.errorText}`));
    page.on('console', (m) => { if (m.type() === 'error') report.consoleErrors.push(m.text()); });
    page.on('pageerror', (e) => report.pageErrors.push(String(e)));

    await page.goto(pageUrl, { waitUntil: 'load', timeout: timeoutMs });
    // The page sets window.softcamTest.done once the viewer is fully loaded and drawn (or failed).
    try {
        await page.waitForFunction(() => window.softcamTest && window.softcamTest.done, null,
                                   { timeout: timeoutMs, polling: 50 });
    } catch (e) {
        report.failures.push(`OpenSeadragon did not report the image fully loaded within ${timeoutMs} ms`);
    }
    report.osd = await page.evaluate(() => window.softcamTest ?? null);
    report.loadMs = Date.now() - started;
    report.fullyLoaded = !!(report.osd && report.osd.fullyLoaded);
    if (report.osd && report.osd.error) report.failures.push(`the page says: ${report.osd.error}`);
    if (report.osd && report.osd.tileFailures && report.osd.tileFailures.length) {
        report.failures.push(`OpenSeadragon failed to load tiles: ${report.osd.tileFailures.join(', ')}`);
    }
    // The screenshot is taken even after a failure: its comparison tells how wrong the page looks.
    await page.locator('#viewer').screenshot({ path: screenshotPath, animations: 'disabled', timeout: 10000 });
} catch (e) {
    report.failures.push(`driving the page failed: ${e.message}`);
} finally {
    await context.close().catch(() => {});
}

if (report.badResponses.length) report.failures.push(`HTTP errors: ${report.badResponses.join(', ')}`);
if (report.failedRequests.length) report.failures.push(`failed requests: ${report.failedRequests.join(', ')}`);
if (report.consoleErrors.length) report.failures.push(`console errors: ${report.consoleErrors.join(' | ')}`);
if (report.pageErrors.length) report.failures.push(`page errors: ${report.pageErrors.join(' | ')}`);
if (!report.fullyLoaded && !report.failures.length) report.failures.push('the image never became fully loaded');
writeFileSync(reportPath, JSON.stringify(report, null, 2) + '\n');
process.exit(0);
