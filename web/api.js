// The HTTP API, one method per endpoint. Errors become ApiError with the server's detail
// (status 0: the server cannot be reached); a 401 on a signed-in request signs out.

export class ApiError extends Error {
  constructor(status, detail) {
    super(detail);
    this.status = status;
    this.detail = detail;
  }
}

/** What the user is told about a failed call: the server's detail, else the error itself. */
export const errorText = (err) => err.detail ?? String(err);

/** `call(false)`; when the server refuses it (409) because work would go with it unless
 * discard=true, `call(true)` once `ask(detail)` says yes, else the refusal stands. */
export async function discardIfAsked(call, ask) {
  try {
    return await call(false);
  } catch (err) {
    const wouldDiscard = err.status === 409 && err.detail.includes('discard=true');
    if (!wouldDiscard || !ask(err.detail)) throw err;
    return call(true);
  }
}

export class Api {
  constructor({ fetchImpl = (...a) => fetch(...a), token = null } = {}) {
    this.fetch = fetchImpl;
    this.token = token;
    this.onUnauthorized = () => {};
  }

  headers(extra = {}) {
    return this.token ? { Authorization: `Bearer ${this.token}`, ...extra } : extra;
  }

  async request(method, path, body, { signal } = {}) {
    const init = { method, headers: this.headers(), signal };
    if (body !== undefined) {
      init.headers['Content-Type'] = 'application/json';
      init.body = JSON.stringify(body);
    }
    const response = await this.send(path, init);
    if (response.status === 204) return null;
    const data = await response.json().catch(() => ({}));
    if (!response.ok) throw this.refusal(response.status, data);
    return data;
  }

  /** fetch `path` under /api; a network failure (not an abort) is ApiError 0. */
  async send(path, init) {
    try {
      return await this.fetch(`/api${path}`, init);
    } catch (err) {
      if (err.name === 'AbortError') throw err;
      throw new ApiError(0, 'the server cannot be reached');
    }
  }

  /** The ApiError of a refused request (its JSON body `data`); a 401 signs out. */
  refusal(status, data) {
    if (status === 401 && this.token) this.onUnauthorized();
    return new ApiError(status, data.detail ?? `HTTP ${status}`);
  }

  login(username, password) { return this.request('POST', '/auth/login', { username, password }); }
  logout() { return this.request('POST', '/auth/logout'); }
  me() { return this.request('GET', '/me'); }
  projects() { return this.request('GET', '/projects'); }
  project(pid) { return this.request('GET', `/projects/${pid}`); }
  videos(pid) { return this.request('GET', `/projects/${pid}/videos`); }
  video(vid) { return this.request('GET', `/videos/${vid}`); }
  deleteVideo(vid, discard = false) {
    return this.request('DELETE', `/videos/${vid}${discard ? '?discard=true' : ''}`);
  }
  tracks(vid, { deleted = false } = {}) {
    return this.request('GET', `/videos/${vid}/tracks${deleted ? '?deleted=true' : ''}`);
  }
  track(tid) { return this.request('GET', `/tracks/${tid}`); }
  revisions(tid) { return this.request('GET', `/tracks/${tid}/revisions`); }
  hints(tid) { return this.request('GET', `/tracks/${tid}/hints`); }
  rounds(tid) { return this.request('GET', `/tracks/${tid}/rounds`); }
  createTrack(vid, body) { return this.request('POST', `/videos/${vid}/tracks`, body); }
  updateTrack(tid, body) { return this.request('PUT', `/tracks/${tid}`, body); }
  deleteTrack(tid) { return this.request('DELETE', `/tracks/${tid}`); }
  restoreTrack(tid) { return this.request('POST', `/tracks/${tid}/restore`); }
  interpolate(vid, body, opts) {
    return this.request('POST', `/videos/${vid}/interpolate`, body, opts);
  }
  objects(vid, { deleted = false } = {}) {
    return this.request('GET', `/videos/${vid}/objects${deleted ? '?deleted=true' : ''}`);
  }
  createObject(vid, body) { return this.request('POST', `/videos/${vid}/objects`, body); }
  updateObject(oid, body) { return this.request('PUT', `/objects/${oid}`, body); }
  deleteObject(oid) { return this.request('DELETE', `/objects/${oid}`); }
  restoreObject(oid) { return this.request('POST', `/objects/${oid}/restore`); }
  submitTrack(tid) { return this.request('POST', `/tracks/${tid}/submit`); }
  review(tid, body) { return this.request('POST', `/tracks/${tid}/review`, body); }
  comments(tid) { return this.request('GET', `/tracks/${tid}/comments`); }
  addComment(tid, body) { return this.request('POST', `/tracks/${tid}/comments`, body); }
  /** Claim (or resume) a task of `kind`; null when there is none for you (204). */
  nextTask(kind, pid) {
    return this.request('GET', `/tasks/next?kind=${kind}${pid ? `&project_id=${pid}` : ''}`);
  }
  dashboard(pid) { return this.request('GET', `/projects/${pid}/dashboard`); }
  agreement(pid) { return this.request('GET', `/projects/${pid}/agreement`); }
  markDouble(vid) { return this.request('POST', `/videos/${vid}/double`); }
  unmarkDouble(vid, discard = false) {
    return this.request('DELETE', `/videos/${vid}/double${discard ? '?discard=true' : ''}`);
  }
  exports(pid) { return this.request('GET', `/projects/${pid}/exports`); }
  createExport(pid, body) { return this.request('POST', `/projects/${pid}/exports`, body); }
  deleteExport(eid) { return this.request('DELETE', `/exports/${eid}`); }
  /** The model's score of a track, or null when it has none (404: not scored). */
  trackScore(tid) { return this.request('GET', `/tracks/${tid}/score`); }
  tasks(pid) { return this.request('GET', `/projects/${pid}/tasks`); }
  /** Give a task to user `userId`, or back to the queue (null). */
  assignTask(taskId, userId) {
    return this.request('POST', `/tasks/${taskId}/assign`, { user_id: userId });
  }
  heartbeat(taskId) { return this.request('POST', `/tasks/${taskId}/heartbeat`); }
  completeTask(taskId) { return this.request('POST', `/tasks/${taskId}/complete`); }
  releaseTask(taskId) { return this.request('POST', `/tasks/${taskId}/release`); }

  /** A file the API serves (a path under /api) as a Blob: the endpoints need the
   * Authorization header, so a plain link cannot fetch them. */
  async file(path) {
    const response = await this.send(path, { headers: this.headers() });
    if (!response.ok) throw this.refusal(response.status, await response.json().catch(() => ({})));
    return response.blob();
  }

  /** A dashboard table as a CSV Blob. */
  dashboardCsv(pid, table) { return this.file(`/projects/${pid}/dashboard.csv?table=${table}`); }

  /** The project's dataset statistics (`tracks`: 'accepted' or 'all'), and as a PNG Blob. */
  stats(pid, tracks) { return this.request('GET', `/projects/${pid}/stats?tracks=${tracks}`); }
  statsPlot(pid, tracks) { return this.file(`/projects/${pid}/stats/plot?tracks=${tracks}`); }

  /** A link to a finished export's file that needs no header for a minute: {url, expires_at}. */
  exportLink(eid) { return this.request('POST', `/exports/${eid}/link`); }

  createProject(body) { return this.request('POST', '/projects', body); }
  updateProject(pid, body) { return this.request('PATCH', `/projects/${pid}`, body); }
  users() { return this.request('GET', '/users'); }
  members(pid) { return this.request('GET', `/projects/${pid}/members`); }
  addMember(pid, body) { return this.request('POST', `/projects/${pid}/members`, body); }
  updateMember(pid, uid, body) { return this.request('PATCH', `/projects/${pid}/members/${uid}`, body); }
  removeMember(pid, uid) { return this.request('DELETE', `/projects/${pid}/members/${uid}`); }
  createUser(body) { return this.request('POST', '/users', body); }
  updateUser(uid, body) { return this.request('PATCH', `/users/${uid}`, body); }

  /** Upload a video file (or a zip of frames) into project `pid`. */
  uploadVideo(pid, file, onProgress) {
    return this.upload(`/projects/${pid}/videos`, file, {}, onProgress);
  }

  /** Import a TAP-Vid dataset file into project `pid` (a pickle, or a zip of shards). */
  uploadImport(pid, file, { format, trackState }, onProgress) {
    return this.upload(`/projects/${pid}/imports`, file,
      { format, track_state: trackState }, onProgress);
  }

  importJob(iid) { return this.request('GET', `/imports/${iid}`); }

  /** POST `file` (multipart field "file", with `fields`) to `path` under /api;
   * `onProgress(fraction)` as its bytes go out (XMLHttpRequest: fetch reports no upload
   * progress). Resolves with the JSON answer, rejects with ApiError (the server's detail:
   * too large, not a video, ...). */
  upload(path, file, fields = {}, onProgress = () => {}) {
    return new Promise((resolve, reject) => {
      const xhr = new XMLHttpRequest();
      xhr.open('POST', `/api${path}`);
      if (this.token) xhr.setRequestHeader('Authorization', `Bearer ${this.token}`);
      xhr.upload.onprogress = (e) => { if (e.lengthComputable) onProgress(e.loaded / e.total); };
      xhr.onerror = () => reject(new ApiError(0, 'the server cannot be reached'));
      xhr.onload = () => {
        let data = {};
        try { data = JSON.parse(xhr.responseText); } catch { /* not JSON: keep {} */ }
        if (xhr.status >= 200 && xhr.status < 300) resolve(data);
        else reject(this.refusal(xhr.status, data));
      };
      const form = new FormData();
      for (const [name, value] of Object.entries(fields)) form.append(name, value);
      form.append('file', file, file.name);
      xhr.send(form);
    });
  }

  /** Frame t as an ImageBitmap (the endpoint needs the Authorization header). */
  async frame(vid, t, { signal } = {}) {
    const response = await this.fetch(`/api/videos/${vid}/frames/${t}`,
      { headers: this.headers(), signal });
    if (!response.ok) throw new ApiError(response.status, `frame ${t}: HTTP ${response.status}`);
    return createImageBitmap(await response.blob());
  }
}
