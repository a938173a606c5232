// The embed: a `<magcomp-app>` element that shows the page in a documentation column.
//
//   <script type="module" src="magcomp/embed.js"></script>
//   <magcomp-app></magcomp-app>
//
// It loads `index.html?embed=1` from the folder this script is in, in an iframe (so the page's
// styles and the host's never mix), and grows the iframe to the page's height, which the
// embedded page posts to its parent. Attributes: `height` (initial height in pixels, default
// 900) and `demo` (present: start with the simulated flight).

class MagcompApp extends HTMLElement {
  connectedCallback() {
    if (this.frame) return;
    const url = new URL('index.html', import.meta.url);
    url.searchParams.set('embed', '1');
    if (this.hasAttribute('demo')) url.searchParams.set('demo', '1');
    const frame = document.createElement('iframe');
    frame.src = url.href;
    frame.title = this.getAttribute('title') || 'magcomp: magnetometer compensation';
    frame.style.cssText = 'display:block;box-sizing:border-box;width:100%;border:1px solid #c9d0d8;border-radius:6px;';
    frame.style.height = `${Number(this.getAttribute('height')) || 900}px`;
    this.frame = frame;
    this.onMessage = (event) => {
      if (event.source !== frame.contentWindow || !event.data || event.data.type !== 'magcomp:height') return;
      const height = Number(event.data.height);
      if (Number.isFinite(height) && height > 0) frame.style.height = `${Math.ceil(height) + 2}px`;
    };
    window.addEventListener('message', this.onMessage);
    if (!this.style.display) this.style.display = 'block';
    this.append(frame);
  }

  disconnectedCallback() {
    window.removeEventListener('message', this.onMessage);
    this.frame?.remove();
    this.frame = null;
  }
}

if (!customElements.get('magcomp-app')) customElements.define('magcomp-app', MagcompApp);
