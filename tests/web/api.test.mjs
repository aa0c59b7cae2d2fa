// api.js against a fake fetch: answers, refusals with the server's detail, a 401 that signs
// out, a server that cannot be reached, aborts passed on, what the user is told, and asking
// before work is discarded.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { Api, ApiError, discardIfAsked, errorText } from '../../web/api.js';

/** A fetch that answers each call with the next of `answers` ({status, body} or an Error). */
function fakeFetch(answers) {
  const calls = [];
  const fetchImpl = async (url, init) => {
    calls.push({ url, init });
    const answer = answers.shift();
    if (answer instanceof Error) throw answer;
    const { status, body } = answer;
    return { status, ok: status >= 200 && status < 300,
      json: async () => {
        if (body === undefined) throw new SyntaxError('no JSON');
        return body;
      },
      blob: async () => `blob of ${url}` };
  };
  return { calls, fetchImpl };
}

test('a request sends JSON with the token and reads the answer; 204 is null', async () => {
  const { calls, fetchImpl } = fakeFetch([{ status: 201, body: { id: 3 } }, { status: 204 }]);
  const api = new Api({ fetchImpl, token: 'tok' });
  assert.deepEqual(await api.createProject({ name: 'p' }), { id: 3 });
  assert.equal(calls[0].url, '/api/projects');
  assert.equal(calls[0].init.method, 'POST');
  assert.equal(calls[0].init.body, '{"name":"p"}');
  assert.deepEqual(calls[0].init.headers, { Authorization: 'Bearer tok',
    'Content-Type': 'application/json' });
  assert.equal(await api.nextTask('points'), null);
});

test('refusals carry the status and the detail; a 401 signs out, every path alike', async () => {
  const { fetchImpl } = fakeFetch([{ status: 409, body: { detail: 'newer revision' } },
    { status: 502 }, { status: 401, body: { detail: 'expired' } },
    { status: 401, body: { detail: 'expired' } }, { status: 200 }]);
  const api = new Api({ fetchImpl, token: 'tok' });
  let signedOut = 0;
  api.onUnauthorized = () => { signedOut += 1; };
  await assert.rejects(api.track(1), { status: 409, detail: 'newer revision' });
  await assert.rejects(api.track(1), { status: 502, detail: 'HTTP 502' });
  await assert.rejects(api.track(1), { status: 401, detail: 'expired' });
  await assert.rejects(api.dashboardCsv(1, 'videos'), { status: 401, detail: 'expired' });
  assert.equal(signedOut, 2);
  assert.equal(await api.dashboardCsv(1, 'videos'),
    'blob of /api/projects/1/dashboard.csv?table=videos');
});

test('a server that cannot be reached is status 0; an abort stays an abort', async () => {
  const abort = Object.assign(new Error('aborted'), { name: 'AbortError' });
  const { fetchImpl } = fakeFetch([new TypeError('Failed to fetch'), abort,
    new TypeError('Failed to fetch')]);
  const api = new Api({ fetchImpl });
  await assert.rejects(api.projects(), { status: 0, detail: 'the server cannot be reached' });
  await assert.rejects(api.projects(), { name: 'AbortError' });
  await assert.rejects(api.statsPlot(1, 'all'), { status: 0 });
});

test('the user is told the server\'s detail, else the error itself', () => {
  assert.equal(errorText(new ApiError(409, 'in review')), 'in review');
  assert.equal(errorText(new Error('track 3 is not a track of this video')),
    'Error: track 3 is not a track of this video');
});

test('work is discarded only when the server says it would be and the user says yes', async () => {
  const wouldLose = new ApiError(409, '3 tracks are on it; pass discard=true to delete them');
  const calls = [];
  const call = (answers) => async (discard) => {
    calls.push(discard);
    const answer = answers.shift();
    if (answer instanceof Error) throw answer;
    return answer;
  };
  assert.equal(await discardIfAsked(call(['gone']), () => assert.fail('asked')), 'gone');
  const asked = [];
  assert.equal(await discardIfAsked(call([wouldLose, 'discarded']),
    (detail) => { asked.push(detail); return true; }), 'discarded');
  assert.deepEqual(asked, [wouldLose.detail]);
  await assert.rejects(discardIfAsked(call([wouldLose]), () => false), wouldLose);
  const computing = new ApiError(409, 'its flow is being computed');
  await assert.rejects(discardIfAsked(call([computing]), () => assert.fail('asked')), computing);
  assert.deepEqual(calls, [false, false, true, false, false]);
});
