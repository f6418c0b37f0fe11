export interface Route {
  name: 'experiments' | 'experiment' | 'compare' | 'paper' | 'notes' | 'studies' | 'study';
  id?: number;
  query: URLSearchParams;
}

/** A page mounts into `root` and returns its cleanup (close event streams, timers, charts). */
export type Page = (root: HTMLElement, route: Route) => () => void;
