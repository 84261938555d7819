// The viewer's frame display: a Vue plugin registering <slicer-frame>.
//
// trame-rca's image display decodes frames in a pool of four images and shows
// whichever finishes loading last, so a large still PNG could land after a
// newer JPEG. This component decodes one frame at a time, keeps only the
// newest waiting one, and shows a frame only if its sequence number is above
// the one on screen: no frame of an older camera after a newer. It also logs
// inputs and displayed frames in window.slicerViewer (bounded) so tests and
// benchmarks can measure input-to-frame latency in the page.
(function () {
  "use strict";
  const TOPIC = "trame.rca.topic.stream";
  const LOG_SIZE = 5000;
  const now = () => performance.timeOrigin + performance.now();
  const log = (window.slicerViewer = window.slicerViewer ||
               { frames: [], inputs: [], errors: [] });
  const keep = (list, item) => {
    list.push(item);
    if (list.length > LOG_SIZE) list.splice(0, list.length - LOG_SIZE);
  };
  const sessionOf = (trame) => {
    const t = trame || window.trame;
    const c = t && t.client && t.client.getConnection && t.client.getConnection();
    return c && c.getSession && c.getSession();
  };

  const SlicerFrame = {
    props: { name: { type: String, default: "slicer" } },
    inject: ["trame"],
    template:
      '<img data-testid="slicer-image" draggable="false" ref="img" alt="volume rendering" ' +
      'style="position:absolute;top:0;left:0;width:100%;height:100%;display:block;' +
      'user-select:none;-webkit-user-drag:none;object-fit:contain" />',
    mounted() {
      this.shown = -1;
      this.pending = null;
      this.busy = false;
      this.url = "";
      this.onInput = (e) => {
        const r = this.$el.getBoundingClientRect();
        keep(log.inputs, {
          t: performance.timeOrigin + e.timeStamp, type: e.type,
          x: e.clientX - r.left, y: r.height - (e.clientY - r.top),
        });
      };
      // on the area that takes the input (it captures the pointer while dragging)
      this.area = this.$el.closest(".remote-controlled-area") || this.$el;
      for (const ev of ["pointerdown", "pointermove", "pointerup", "wheel"]) {
        this.area.addEventListener(ev, this.onInput, { passive: true, capture: true });
      }
      this.session = sessionOf(this.trame);
      if (this.session) {
        this.subscription = this.session.subscribe(TOPIC, ([msg]) => this.onFrame(msg));
      }
    },
    beforeUnmount() {
      for (const ev of ["pointerdown", "pointermove", "pointerup", "wheel"]) {
        this.area.removeEventListener(ev, this.onInput, { capture: true });
      }
      if (this.session && this.subscription) this.session.unsubscribe(this.subscription);
      if (this.url) URL.revokeObjectURL(this.url);
    },
    methods: {
      onFrame(msg) {
        if (!msg || msg.name !== this.name || !msg.meta) return;
        const seq = Number(msg.meta.seq);
        if (!(seq > this.shown)) return;
        if (this.pending && Number(this.pending.meta.seq) > seq) return;
        this.pending = { meta: msg.meta, content: msg.content, received: now() };
        if (!this.busy) this.drain();
      },
      async drain() {
        this.busy = true;
        while (this.pending) {
          const { meta, content, received } = this.pending;
          this.pending = null;
          const seq = Number(meta.seq);
          if (!(seq > this.shown)) continue;
          const url = URL.createObjectURL(new Blob([content], { type: meta.type }));
          const img = new Image();
          img.src = url;
          try {
            await img.decode();
          } catch (e) {
            // decode() may refuse where loading works (e.g. a hidden page): wait for load
            const ok = img.complete && img.naturalWidth > 0 ? true : await new Promise((res) => {
              img.onload = () => res(true);
              img.onerror = () => res(false);
            });
            if (!ok) {
              keep(log.errors, { seq, error: String(e), t: now() });
              URL.revokeObjectURL(url);
              continue;
            }
          }
          if (!(seq > this.shown) || !this.$refs.img) {
            URL.revokeObjectURL(url);
            continue;
          }
          this.$refs.img.src = url;
          if (this.url) URL.revokeObjectURL(this.url);
          this.url = url;
          this.shown = seq;
          keep(log.frames, Object.assign({}, meta, { received, displayed: now() }));
        }
        this.busy = false;
      },
    },
  };
  // The orientation axes: the world x, y, z as the camera sees them (the
  // server sends each axis' screen offset and the back-to-front order).
  const COLORS = { x: "#e8504a", y: "#58c35a", z: "#4a8ef0" };
  const SlicerAxes = {
    props: { axes: { type: Object, default: null } },
    computed: {
      lines() {
        const a = this.axes;
        if (!a) return [];
        return (a.order || ["x", "y", "z"]).map((k) => ({
          k, x2: 36 + a[k][0], y2: 36 + a[k][1], c: COLORS[k],
          tx: 36 + 1.25 * a[k][0], ty: 36 + 1.25 * a[k][1] + 4,
        }));
      },
    },
    template:
      '<svg data-testid="slicer-axes" width="72" height="72" viewBox="0 0 72 72" ' +
      'style="display:block;margin:8px auto 0">' +
      '<g v-for="l in lines" :key="l.k" :data-axis="l.k">' +
      '<line x1="36" y1="36" :x2="l.x2" :y2="l.y2" :stroke="l.c" stroke-width="2.5" ' +
      'stroke-linecap="round" />' +
      '<text :x="l.tx" :y="l.ty" :fill="l.c" font-size="11" font-family="sans-serif" ' +
      'text-anchor="middle">{{ l.k }}</text></g></svg>',
  };

  // The screenshot button: the still PNG and its scene.toml, downloaded. The
  // page's own URL carries the token (as wslink's secret); the cookie set
  // with it also works for same-origin requests.
  const withToken = (name) => {
    const secret = new URLSearchParams(window.location.search).get("secret");
    return name + (secret ? "?token=" + encodeURIComponent(secret) : "");
  };
  const download = async (name, as) => {
    const r = await fetch(withToken(name), { credentials: "same-origin", cache: "no-store" });
    if (!r.ok) throw new Error(name + ": HTTP " + r.status);
    const url = URL.createObjectURL(await r.blob());
    const a = document.createElement("a");
    a.href = url;
    a.download = as;
    document.body.appendChild(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 10000);
  };
  log.screenshot = async () => {
    const stamp = new Date().toISOString().replace(/[-:]/g, "").replace(/\..*/, "");
    try {
      await download("image.png", "slicer-" + stamp + ".png");
      await download("scene.toml", "slicer-" + stamp + ".toml");
    } catch (e) {
      keep(log.errors, { screenshot: String(e), t: now() });
    }
  };

  window.slicer_viewer = {
    install(app) {
      app.component("slicer-frame", SlicerFrame);
      app.component("slicer-axes", SlicerAxes);
      app.config.globalProperties.slicerScreenshot = () => log.screenshot();
    },
  };
})();
