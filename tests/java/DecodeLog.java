// What lcm-spy does with our jar, without its window: every event of the given LCM logs is
// matched to a gcslam class by the fingerprint in its first 8 bytes (as lcm-spy's type
// database does) and decoded with it. Prints one line per type; exits 1 if an event has no
// class, decodes to a class other than its channel's type, or fails to decode.
import java.io.DataInputStream;
import java.io.ByteArrayInputStream;
import java.io.File;
import java.util.TreeMap;
import java.util.Map;
import java.util.jar.JarFile;
import java.util.jar.JarEntry;
import java.util.Enumeration;
import lcm.logging.Log;

public class DecodeLog {
  public static void main(String[] args) throws Exception {
    // args[0]: our jar; the rest: LCM logs whose channel names are the type names.
    Map<Long, Class<?>> byFingerprint = new TreeMap<>();
    try (JarFile jar = new JarFile(args[0])) {
      for (Enumeration<JarEntry> e = jar.entries(); e.hasMoreElements();) {
        String n = e.nextElement().getName();
        if (!n.startsWith("gcslam/") || !n.endsWith(".class") || n.contains("$")) continue;
        Class<?> c = Class.forName(n.replace('/', '.').replace(".class", ""));
        byFingerprint.put(c.getField("LCM_FINGERPRINT").getLong(null), c);
      }
    }
    System.out.println(byFingerprint.size() + " types in " + args[0]);
    Map<String, Integer> decoded = new TreeMap<>();
    int bad = 0;
    for (int i = 1; i < args.length; ++i) {
      Log log = new Log(args[i], "r");
      while (true) {
        Log.Event ev;
        try {
          ev = log.readNext();
        } catch (java.io.EOFException eof) {
          break;
        }
        long fp = new DataInputStream(new ByteArrayInputStream(ev.data)).readLong();
        Class<?> c = byFingerprint.get(fp);
        if (c == null) {
          System.out.println("no class for " + ev.channel);
          ++bad;
          continue;
        }
        try {
          c.getConstructor(byte[].class).newInstance((Object) ev.data);
        } catch (Exception ex) {
          System.out.println(ev.channel + " failed to decode: " + ex.getCause());
          ++bad;
          continue;
        }
        if (!c.getSimpleName().equals(ev.channel)) {
          System.out.println(ev.channel + " decoded as " + c.getSimpleName());
          ++bad;
          continue;
        }
        decoded.merge(c.getSimpleName(), 1, Integer::sum);
      }
      log.close();
    }
    for (Map.Entry<String, Integer> e : decoded.entrySet())
      System.out.println("decoded " + e.getKey() + " x" + e.getValue());
    System.out.println(decoded.size() + " types decoded, " + bad + " failures");
    System.exit(bad == 0 ? 0 : 1);
  }
}
